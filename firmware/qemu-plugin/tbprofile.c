/*
 * tbprofile: a QEMU TCG plugin that profiles the guest instructions executed between two
 * addresses by translated block (firmware/README.md, "Where the instructions go").
 *
 *   qemu-system-arm ... -plugin ./libtbprofile.so,begin=0x<addr>,end=0x<addr>,skip=<n>,take=<n>,out=<file>
 *
 * Counting is on from the (skip+1)-th execution of `begin` to the following `end`, for `take`
 * such passes (the firmware's measured ticks in order: the empty pair, then each tick kind's
 * rows). Each executed block adds its instruction count to its own counter; at exit `out` gets
 * one line per block, "<start address> <instructions in it> <instructions executed>", which
 * firmware/tools/profile.py maps to (inlined) source functions with addr2line.
 * The API subset is written out as in tickcount.c.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t, struct qemu_plugin_tb *);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int, void *);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t, void *);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t, qemu_plugin_vcpu_tb_trans_cb_t);
void qemu_plugin_register_vcpu_tb_exec_cb(struct qemu_plugin_tb *, qemu_plugin_vcpu_udata_cb_t,
                                          enum qemu_plugin_cb_flags, void *);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *,
                                            qemu_plugin_vcpu_udata_cb_t,
                                            enum qemu_plugin_cb_flags, void *);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *);
uint64_t qemu_plugin_tb_vaddr(const struct qemu_plugin_tb *);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *, size_t);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t, qemu_plugin_udata_cb_t, void *);
#define EXPORT __attribute__((visibility("default")))
EXPORT int qemu_plugin_version = 1;

struct block {
    uint64_t vaddr, n, executed;
    struct block *next;
};

static struct block *blocks;
static uint64_t begin_addr, end_addr, skip, take = 1;
static uint64_t begins;  /* executions of `begin` so far */
static int on;           /* counting */
static const char *out_path = "tbprofile.txt";

static void on_begin(unsigned int vcpu, void *udata)
{
    (void)vcpu; (void)udata;
    on = begins >= skip && begins < skip + take;
    begins++;
}

static void on_end(unsigned int vcpu, void *udata)
{
    (void)vcpu; (void)udata;
    on = 0;
}

static void on_exec(unsigned int vcpu, void *udata)
{
    (void)vcpu;
    if (on) {
        struct block *b = udata;
        b->executed += b->n;
    }
}

static void on_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    size_t n = qemu_plugin_tb_n_insns(tb);
    struct block *b = calloc(1, sizeof *b);
    if (!b) {
        abort();
    }
    b->vaddr = qemu_plugin_tb_vaddr(tb);
    b->n = n;
    b->next = blocks;
    blocks = b;
    qemu_plugin_register_vcpu_tb_exec_cb(tb, on_exec, QEMU_PLUGIN_CB_NO_REGS, b);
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

static void write_profile(qemu_plugin_id_t id, void *udata)
{
    (void)id; (void)udata;
    FILE *f = fopen(out_path, "w");
    if (!f) {
        return;
    }
    fprintf(f, "# passes %llu-%llu of %llu\n", (unsigned long long)skip,
            (unsigned long long)(skip + take), (unsigned long long)begins);
    for (struct block *b = blocks; b; b = b->next) {
        if (b->executed) {
            fprintf(f, "0x%llx %llu %llu\n", (unsigned long long)b->vaddr,
                    (unsigned long long)b->n, (unsigned long long)b->executed);
        }
    }
    fclose(f);
}

EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc,
                               char **argv)
{
    (void)info;
    for (int i = 0; i < argc; i++) {
        if (strncmp(argv[i], "begin=", 6) == 0) {
            begin_addr = strtoull(argv[i] + 6, NULL, 0) & ~1ull;
        } else if (strncmp(argv[i], "end=", 4) == 0) {
            end_addr = strtoull(argv[i] + 4, NULL, 0) & ~1ull;
        } else if (strncmp(argv[i], "skip=", 5) == 0) {
            skip = strtoull(argv[i] + 5, NULL, 0);
        } else if (strncmp(argv[i], "take=", 5) == 0) {
            take = strtoull(argv[i] + 5, NULL, 0);
        } else if (strncmp(argv[i], "out=", 4) == 0) {
            out_path = argv[i] + 4;
        } else {
            fprintf(stderr, "tbprofile: unknown argument %s\n", argv[i]);
            return -1;
        }
    }
    if (!begin_addr || !end_addr) {
        fprintf(stderr, "tbprofile: begin= and end= are required\n");
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb_trans);
    qemu_plugin_register_atexit_cb(id, write_profile, NULL);
    return 0;
}
