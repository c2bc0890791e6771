/*
 * tickcount: a QEMU TCG plugin that counts the guest instructions executed between two
 * addresses, once per pass (firmware/README.md, "Instruction counts").
 *
 *   qemu-system-arm ... -plugin ./libtickcount.so,begin=0x<addr>,end=0x<addr>,out=<file>
 *
 * Every translated block adds its instruction count to a counter when it executes; the first
 * instruction at `begin` and at `end` take a snapshot of it, and each begin -> end difference is
 * written to `out`, one per line, when QEMU exits. The difference counts the instructions from
 * the block that starts at `begin` to the block that starts at `end`, so it carries a small
 * constant offset that the firmware measures with an empty begin/end pair first.
 *
 * Debian's QEMU (7.2) is built with plugin support but ships no plugins, so this is built by
 * scripts/firmware.sh with the system C compiler. The few declarations of QEMU's plugin API
 * (version 1) that it uses are written out below instead of including qemu-plugin.h, which
 * Debian does not package.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* --- QEMU plugin API, version 1 (the subset used) --- */
typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS };
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t, struct qemu_plugin_tb *);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int, void *);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t, void *);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t, qemu_plugin_vcpu_tb_trans_cb_t);
void qemu_plugin_register_vcpu_tb_exec_inline(struct qemu_plugin_tb *, enum qemu_plugin_op,
                                              void *, uint64_t);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *,
                                            qemu_plugin_vcpu_udata_cb_t,
                                            enum qemu_plugin_cb_flags, void *);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *, size_t);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t, qemu_plugin_udata_cb_t, void *);
#define EXPORT __attribute__((visibility("default")))
EXPORT int qemu_plugin_version = 1;
/* --- end of the API subset --- */

static uint64_t count;     /* instructions executed so far (whole blocks) */
static uint64_t at_begin;  /* count at the last `begin` */
static uint64_t begin_addr, end_addr;
static const char *out_path = "tickcount.txt";
static uint64_t *deltas;
static size_t n_deltas, cap_deltas;

static void on_begin(unsigned int vcpu, void *udata)
{
    (void)vcpu; (void)udata;
    at_begin = count;
}

static void on_end(unsigned int vcpu, void *udata)
{
    (void)vcpu; (void)udata;
    if (n_deltas == cap_deltas) {
        cap_deltas = cap_deltas ? 2 * cap_deltas : 1024;
        deltas = realloc(deltas, cap_deltas * sizeof *deltas);
        if (!deltas) {
            abort();
        }
    }
    deltas[n_deltas++] = count - at_begin;
}

static void on_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    size_t n = qemu_plugin_tb_n_insns(tb);
    qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &count, n);
    for (size_t i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t va = qemu_plugin_insn_vaddr(insn);
        if (va == begin_addr) {
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_begin, QEMU_PLUGIN_CB_NO_REGS, NULL);
        }
        if (va == end_addr) {
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_end, QEMU_PLUGIN_CB_NO_REGS, NULL);
        }
    }
}

static void write_counts(qemu_plugin_id_t id, void *udata)
{
    (void)id; (void)udata;
    FILE *f = fopen(out_path, "w");
    if (!f) {
        return;
    }
    fprintf(f, "# total %llu\n", (unsigned long long)count);
    for (size_t i = 0; i < n_deltas; i++) {
        fprintf(f, "%llu\n", (unsigned long long)deltas[i]);
    }
    fclose(f);
}

EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc,
                               char **argv)
{
    (void)info;
    for (int i = 0; i < argc; i++) {
        if (strncmp(argv[i], "begin=", 6) == 0) {
            begin_addr = strtoull(argv[i] + 6, NULL, 0) & ~1ull; /* drop the Thumb bit */
        } else if (strncmp(argv[i], "end=", 4) == 0) {
            end_addr = strtoull(argv[i] + 4, NULL, 0) & ~1ull;
        } else if (strncmp(argv[i], "out=", 4) == 0) {
            out_path = argv[i] + 4;
        } else {
            fprintf(stderr, "tickcount: unknown argument %s\n", argv[i]);
            return -1;
        }
    }
    if (!begin_addr || !end_addr) {
        fprintf(stderr, "tickcount: begin= and end= are required\n");
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb_trans);
    qemu_plugin_register_atexit_cb(id, write_counts, NULL);
    return 0;
}
