//! smqt-core on a Cortex-M7 (QEMU `mps2-an500`), and the same image on a Cortex-M4F
//! (`mps2-an386`): runs the S3QT tick (Theorem 2, real-time SOCP, 3 × thrust-direction control and
//! mixer) and the S2QT tick (Theorem 1, closed-form allocation) over the recorded states of
//! `states.rs`, and prints every command over semihosting, as the bit patterns of the `f64`s.
//!
//! Output lines (all numbers of a command row in hex `f64` bits, see `ticks::Commands::write_row`):
//! - `s3qt <row> <stack bytes> <hex> …` and `s2qt <row> <stack bytes> <hex> …`, one per state;
//! - `r3qt …` and `r2qt …`: the same states through the robust ticks (`ticks::RobustTick`: the
//!   robust layer's prediction over a 30 ms latency and its disturbance observer), whose rows
//!   append the layer's horizon, predicted state and estimate (`ticks::RobustCommands`);
//! - `ram s3qt <bytes> s2qt <bytes> r3qt <bytes> r2qt <bytes>`: the size of the tick objects
//!   (parameters, solver state, the robust layer's command history and observer);
//! - `done`.
//!
//! **Stack high-water.** Before every tick the 32 KiB below the current stack pointer are painted
//! with a pattern; after it the lowest overwritten word gives the tick's stack depth (bytes below
//! the caller's stack pointer).
//!
//! **Instruction counts.** Each tick sits between calls of `smqt_tick_begin` and `smqt_tick_end`;
//! `firmware/qemu-plugin/tickcount.c` counts the instructions between them (`firmware/README.md`).
//! A first begin/end pair with nothing between them gives the overhead of the markers.
//!
//! **No panic path.** The panic handler calls a function that exists nowhere, so the image links
//! only if LLVM has removed every call to it, i.e. no reachable code in the tick (nor anywhere
//! else in the image) can panic.
#![no_std]
#![no_main]

mod out;
#[allow(clippy::all)]
mod states;
// shared with tests/firmware_compare.rs, which uses what the firmware does not
#[allow(dead_code)]
mod ticks;

use core::sync::atomic::{compiler_fence, Ordering};
use cortex_m_rt::entry;
use cortex_m_semihosting::debug;

use ticks::{Commands, RobustCommands, TickInput};

/// Pattern of the painted stack.
const PAINT: u32 = 0xA5C3_5AC3;
/// Bytes painted below the stack pointer before each tick.
const PAINT_BYTES: usize = 32 * 1024;

#[cfg(not(feature = "panic-sites"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    extern "C" {
        /// Deliberately undefined: any reachable panic makes the link fail.
        fn smqt_firmware_panic_is_reachable() -> !;
    }
    // SAFETY: never runs; the symbol does not exist, so this only links when unreachable.
    unsafe { smqt_firmware_panic_is_reachable() }
}

/// `--features panic-sites`: a panic handler that exists, so that the image links and the panic
/// call sites can be listed (`scripts/firmware.sh panic-sites`). Never for the real image.
#[cfg(feature = "panic-sites")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}

static mut BEGIN_MARK: u32 = 0;
static mut END_MARK: u32 = 0;

/// Start marker of a measured tick (its address is what the instruction-count plugin watches).
#[no_mangle]
#[inline(never)]
pub extern "C" fn smqt_tick_begin(k: u32) {
    // SAFETY: single-threaded; a volatile store keeps the function distinct and not elided.
    unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(BEGIN_MARK), k) };
    compiler_fence(Ordering::SeqCst);
}

/// End marker of a measured tick.
#[no_mangle]
#[inline(never)]
pub extern "C" fn smqt_tick_end(k: u32) {
    compiler_fence(Ordering::SeqCst);
    // SAFETY: as above.
    unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(END_MARK), k) };
}

fn stack_pointer() -> usize {
    cortex_m::register::msp::read() as usize
}

/// Paints `PAINT_BYTES` below the current stack pointer (leaving 256 bytes for this frame).
#[inline(never)]
fn paint() -> (usize, usize) {
    let top = stack_pointer().wrapping_sub(256) & !3;
    let bottom = top.wrapping_sub(PAINT_BYTES);
    for a in (bottom..top).step_by(4) {
        // SAFETY: [bottom, top) is free stack below this frame, inside RAM (512 KiB).
        unsafe { core::ptr::write_volatile(a as *mut u32, PAINT) };
    }
    (bottom, top)
}

/// The lowest word of `[bottom, top)` that no longer holds the pattern.
#[inline(never)]
fn lowest_touched(bottom: usize, top: usize) -> usize {
    for a in (bottom..top).step_by(4) {
        // SAFETY: painted region, as above.
        if unsafe { core::ptr::read_volatile(a as *const u32) } != PAINT {
            return a;
        }
    }
    top
}

#[inline(never)]
fn run_s3qt(tick: &mut ticks::S3qtTick, input: &TickInput<3>) -> Commands<3> {
    tick.run(input)
}

#[inline(never)]
fn run_s2qt(tick: &mut ticks::S2qtTick, input: &TickInput<2>) -> Commands<2> {
    tick.run(input)
}

#[inline(never)]
fn run_r3qt(tick: &mut ticks::RobustS3qtTick, k: u32, input: &TickInput<3>) -> RobustCommands<3> {
    tick.run(k, input)
}

#[inline(never)]
fn run_r2qt(tick: &mut ticks::RobustS2qtTick, k: u32, input: &TickInput<2>) -> RobustCommands<2> {
    tick.run(k, input)
}

/// Runs `f` between the markers with the stack painted; returns its result and stack depth.
fn measured<T>(k: u32, f: impl FnOnce() -> T) -> (T, usize) {
    let (bottom, top) = paint();
    let sp = stack_pointer();
    smqt_tick_begin(k);
    let r = f();
    smqt_tick_end(k);
    let low = lowest_touched(bottom, top);
    (r, sp.saturating_sub(low))
}

/// Prints one output line: `name`, the row index, the stack depth and the `n` values of `row`.
fn print_row(line: &mut out::Line, name: &[u8], k: usize, stack: usize, row: &[f64], n: usize) {
    line.clear();
    line.bytes(name);
    line.byte(b' ');
    line.dec(k as u32);
    line.byte(b' ');
    line.dec(stack as u32);
    for v in row.iter().take(n) {
        line.byte(b' ');
        line.hex64(v.to_bits());
    }
    line.byte(b'\n');
    line.flush();
}

/// Values in the longest output row (the robust S3QT tick's 63).
const ROW_CAP: usize = 80;

fn print_commands<const N: usize>(
    line: &mut out::Line,
    name: &[u8],
    k: usize,
    stack: usize,
    c: &Commands<N>,
) {
    let mut row = [0.0f64; ROW_CAP];
    let n = c.write_row(&mut row);
    print_row(line, name, k, stack, &row, n);
}

fn print_robust<const N: usize>(
    line: &mut out::Line,
    name: &[u8],
    k: usize,
    stack: usize,
    c: &RobustCommands<N>,
) {
    let mut row = [0.0f64; ROW_CAP];
    let n = c.write_row(&mut row);
    print_row(line, name, k, stack, &row, n);
}

#[entry]
fn main() -> ! {
    let mut line = out::Line::new();
    let (Ok(mut s3qt), Ok(mut s2qt), Ok(mut r3qt), Ok(mut r2qt)) = (
        ticks::s3qt_tick(&states::S3QT_CONFIG),
        ticks::s2qt_tick(&states::S2QT_CONFIG),
        ticks::robust_s3qt_tick(&states::S3QT_CONFIG, states::S3QT_SPACING),
        ticks::robust_s2qt_tick(&states::S2QT_CONFIG, states::S2QT_SPACING),
    ) else {
        line.bytes(b"error: the ticks could not be built\n");
        line.flush();
        debug::exit(debug::EXIT_FAILURE);
        loop {}
    };

    // The markers' own cost: an empty measured section.
    let _ = measured(0, || ());

    for (k, row) in states::S3QT.iter().enumerate() {
        let input = TickInput::<3>::from_row(row);
        let (c, stack) = measured(k as u32, || run_s3qt(&mut s3qt, &input));
        print_commands(&mut line, b"s3qt", k, stack, &c);
    }
    for (k, row) in states::S2QT.iter().enumerate() {
        let input = TickInput::<2>::from_row(row);
        let (c, stack) = measured(k as u32, || run_s2qt(&mut s2qt, &input));
        print_commands(&mut line, b"s2qt", k, stack, &c);
    }
    for (k, row) in states::S3QT.iter().enumerate() {
        let input = TickInput::<3>::from_row(row);
        let (c, stack) = measured(k as u32, || run_r3qt(&mut r3qt, k as u32, &input));
        print_robust(&mut line, b"r3qt", k, stack, &c);
    }
    for (k, row) in states::S2QT.iter().enumerate() {
        let input = TickInput::<2>::from_row(row);
        let (c, stack) = measured(k as u32, || run_r2qt(&mut r2qt, k as u32, &input));
        print_robust(&mut line, b"r2qt", k, stack, &c);
    }

    line.clear();
    line.bytes(b"ram s3qt ");
    line.dec(core::mem::size_of::<ticks::S3qtTick>() as u32);
    line.bytes(b" s2qt ");
    line.dec(core::mem::size_of::<ticks::S2qtTick>() as u32);
    line.bytes(b" r3qt ");
    line.dec(core::mem::size_of::<ticks::RobustS3qtTick>() as u32);
    line.bytes(b" r2qt ");
    line.dec(core::mem::size_of::<ticks::RobustS2qtTick>() as u32);
    line.bytes(b"\ndone\n");
    line.flush();
    debug::exit(debug::EXIT_SUCCESS);
    loop {}
}
