// The real Arduino sketch (firmware/sketch/labkit_rig) for the Uno, running in simavr, behind
// a file descriptor: the AVR-in-the-loop board of labkit.rig.avrsim.AvrSimRig.
//
//   labkit_avr_board [--free-run] ELF [FD]
//
//   ELF         the Uno build of the sketch (make -C firmware sketch-uno:
//               build/uno/labkit_rig.elf), run on an ATmega328P at 16 MHz.
//   FD          an inherited pty master (both directions); without it, reads stdin and
//               writes stdout.
//   --free-run  do not pace simulated time to the wall clock (to measure the simulator's
//               top speed); the host link then runs in simulated time, faster or slower
//               than real time.
//
// What is simulated around the chip:
// * UART0 <-> FD. Bytes from the host wait in a FIFO here and enter the AVR's receiver one
//   per byte time at the baud rate the sketch configured, and only while simavr says it has
//   room (XON/XOFF), so none is dropped. Where a real ATmega328P's 2-byte receive buffer
//   would have overrun (the firmware left the RX interrupt masked for over ~3 byte times)
//   the byte is still delivered and counted (rx_overruns_on_real_uart). Bytes the sketch
//   sends (at its baud rate: simavr paces UDRE) are written to FD without blocking from a
//   user-space buffer.
// * The H-bridge and motor. The sketch drives IN1 on pin 6 (PD6 = OC0A) and IN2 on pin 5
//   (PD5 = OC0B) with analogWrite(), which switches the pin to a plain digital output for
//   0 and 255. So the duty is read from Timer0's registers (OCR0x and the COM bits) or,
//   when the PWM is disconnected, from PORTD; u = SUPPLY_V * (duty_IN1 - duty_IN2). The
//   first-order motor dω/dt = (K·u − ω)/τ (K = 33 rad/s/V, τ = 20 ms, as in
//   firmware/host/board_main.cpp) is stepped exactly (zero-order hold) every 100 µs of
//   simulated time, so a PWM change mid-tick is seen within 100 µs.
// * The tachometer on A0: V = ω / TACH_RAD_S_PER_V + TACH_OFFSET_V (the sketch's constants),
//   clipped to 0..5 V (a real ADC input cannot go further), fed to ADC0 in millivolts with
//   AVCC = AREF = 5 V.
// * Wall-clock pacing: every 500 µs of simulated time the simulation is compared with
//   CLOCK_MONOTONIC and sleeps if it is ahead, so the 200 ms watchdog and the 1 kHz tick
//   mean what they say. If the host machine is too slow, simulated time lags (it never
//   skips): the host then sees a board slower than real time (the exit statistics say so).
//
// On exit (status 0: the host side of the pty closed (EOF/EIO) or SIGTERM/SIGINT) one line
// of statistics goes to stderr, starting "avr-sim stats:": simulated and wall seconds,
// simulated MHz achieved, the Timer1 tick rate and ISR duration measured from the
// interrupt controller, bytes each way, would-be receive overruns. Status 1: the firmware could not be loaded or the
// AVR crashed; 2: a bad command line.
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_cycle_timers.h"
#include "sim_elf.h"
#include "sim_interrupts.h"
#include "sim_io.h"
#include "sim_irq.h"
#include "sim_time.h"

// The accessors of simavr's UART receive FIFO (avr_uart.h declares its type only).
DEFINE_FIFO(uint16_t, uart_fifo);

// ------------------------------------------------------------------ the board
#define MCU_NAME "atmega328p"
#define F_CPU_HZ 16000000u
#define VCC_MV 5000u          // Uno: AVCC = VCC = 5 V, the ADC's DEFAULT reference

// Data-space addresses of the ATmega328P registers the motor model reads
// (avr-libc iom328p.h: _SFR_IO8(x) = x + 0x20).
#define REG_DDRD 0x2A
#define REG_PORTD 0x2B
#define REG_TCCR0A 0x44
#define REG_OCR0A 0x47
#define REG_OCR0B 0x48
#define BIT_COM0A1 7
#define BIT_COM0B1 5
#define PIN_IN1_PD 6          // Uno pin 6 = PD6 = OC0A
#define PIN_IN2_PD 5          // Uno pin 5 = PD5 = OC0B
#define TIMER1_COMPA_VECTOR 11  // the sketch's tick ISR (TIMER1_COMPA_vect)

// The sketch's constants (labkit_rig.ino): keep them equal.
static const double SUPPLY_V = 12.0;          // u = SUPPLY_V -> 100 % duty
static const double TACH_RAD_S_PER_V = 100.0;
static const double TACH_OFFSET_V = 0.0;

// The plant of firmware/host/board_main.cpp.
static const double PLANT_K = 33.0;           // rad/s per V
static const double PLANT_TAU = 0.02;         // s
static const uint32_t PLANT_STEP_US = 100;    // simulated µs between motor steps

static const uint32_t SLICE_US = 500;         // simulated µs between fd polls / pacing

static volatile sig_atomic_t g_stop = 0;
static void on_signal(int sig) { (void)sig; g_stop = 1; }

static int64_t mono_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

// simavr's messages go to stderr: stdout may be the serial link itself.
static void log_to_stderr(avr_t* avr, const int level, const char* format, va_list ap) {
    if (avr && level > avr->log) return;
    vfprintf(stderr, format, ap);
}

// ------------------------------------------------------------------ host -> AVR
// Bytes read from the host wait here and enter the AVR's receiver one per byte time, as on
// a wire, and only while simavr's receive FIFO has room (XON .. XOFF): none is dropped.
typedef struct {
    uint8_t data[1 << 16];
    size_t head, len;
} ByteQueue;

// UCSR0A, UBRR0L/H: the baud rate the sketch set (Serial.begin).
#define REG_UCSR0A 0xC0
#define BIT_U2X0 1
#define REG_UBRR0L 0xC4
#define REG_UBRR0H 0xC5
// simavr counts 11 bits a byte (start, 8 data, a parity bit even when there is none,
// stop); the receiver is fed at that rate so its FIFO does not creep up.
#define SIMAVR_BITS_PER_BYTE 11

typedef struct {
    avr_irq_t* uart_input;     // UART_IRQ_INPUT: a byte into the AVR's receiver
    avr_uart_t* uart;          // to see how many received bytes the firmware has not read
    int ready;                 // 1 after XON, 0 after XOFF: the receiver has room
    ByteQueue pending;
    uint64_t bytes_in;         // delivered to the AVR
    uint64_t overruns;         // bytes a real ATmega328P would have lost (see rx_line_tick)
    size_t max_pending;        // deepest the queue got, bytes
} RxBridge;

// One byte time of the UART as the sketch configured it, in cycles.
static avr_cycle_count_t uart_byte_cycles(const avr_t* avr) {
    const uint32_t ubrr = avr->data[REG_UBRR0L] | ((avr->data[REG_UBRR0H] & 0x0F) << 8);
    const uint32_t cycles_per_bit = (ubrr + 1) * ((avr->data[REG_UCSR0A] & (1u << BIT_U2X0)) ? 8 : 16);
    return (avr_cycle_count_t)cycles_per_bit * SIMAVR_BITS_PER_BYTE;
}

// Every byte time: the next host byte starts arriving. A real ATmega328P holds two
// received bytes in UDR0 plus one in its shift register; if three are still unread when the
// next start bit comes, that byte is lost (data overrun, DOR0). simavr's receiver instead
// buffers 64 bytes, so here the byte is delivered anyway and the would-be loss is counted:
// it shows firmware that leaves the receive interrupt masked too long.
static avr_cycle_count_t rx_line_tick(avr_t* avr, avr_cycle_count_t when, void* param) {
    RxBridge* rx = (RxBridge*)param;
    if (rx->ready && rx->pending.len > 0) {
        if (rx->uart && uart_fifo_get_read_size(&rx->uart->input) >= 3) rx->overruns++;
        const uint8_t byte = rx->pending.data[rx->pending.head];
        rx->pending.head = (rx->pending.head + 1) % sizeof(rx->pending.data);
        rx->pending.len--;
        rx->bytes_in++;
        avr_raise_irq(rx->uart_input, byte);  // may call on_uart_xoff: the FIFO is full
    }
    return when + uart_byte_cycles(avr);
}

// Queues bytes from the host; false if the queue is full (the host outran the AVR by
// 64 KiB, which a host waiting for ACKs never does).
static int rx_queue(RxBridge* rx, const uint8_t* data, size_t n) {
    ByteQueue* q = &rx->pending;
    if (n > sizeof(q->data) - q->len) return 0;
    for (size_t i = 0; i < n; ++i) q->data[(q->head + q->len + i) % sizeof(q->data)] = data[i];
    q->len += n;
    if (q->len > rx->max_pending) rx->max_pending = q->len;
    return 1;
}

static void on_uart_xon(struct avr_irq_t* irq, uint32_t value, void* param) {
    (void)irq; (void)value;
    ((RxBridge*)param)->ready = 1;
}

static void on_uart_xoff(struct avr_irq_t* irq, uint32_t value, void* param) {
    (void)irq;
    if (value) ((RxBridge*)param)->ready = 0;
}

// simavr's UART0 (its avr_uart_t starts with the avr_io_t it registered); NULL if absent.
static avr_uart_t* find_uart0(avr_t* avr) {
    for (avr_io_t* io = avr->io_port; io; io = io->next) {
        if (io->kind && !strcmp(io->kind, "uart") && ((avr_uart_t*)io)->name == '0')
            return (avr_uart_t*)io;
    }
    return NULL;
}

// ------------------------------------------------------------------ AVR -> host
typedef struct {
    int fd;
    uint8_t data[1 << 20];     // about 40 s of 1 kHz SAMPLEs if the host stalls
    size_t len;
    uint64_t bytes_out;        // sent by the AVR
    uint64_t overflowed;       // bytes dropped because the host stalled for that long
    int failed;                // the fd is gone
} TxBridge;

static void on_uart_output(struct avr_irq_t* irq, uint32_t value, void* param) {
    (void)irq;
    TxBridge* tx = (TxBridge*)param;
    tx->bytes_out++;
    if (tx->len < sizeof(tx->data)) tx->data[tx->len++] = (uint8_t)value;
    else tx->overflowed++;
}

// Writes what the fd takes now; 0 once the fd is gone (host closed the pty).
static int tx_flush(TxBridge* tx) {
    while (tx->len > 0 && !tx->failed) {
        const ssize_t w = write(tx->fd, tx->data, tx->len);
        if (w > 0) {
            memmove(tx->data, tx->data + w, tx->len - (size_t)w);
            tx->len -= (size_t)w;
        } else if (w < 0 && errno == EINTR) {
            continue;
        } else if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
            break;
        } else {
            tx->failed = 1;
        }
    }
    return !tx->failed;
}

// Reads everything the host has sent into the RX queue; 0 on EOF/EIO (host gone).
static int rx_poll(int fd, RxBridge* rx) {
    uint8_t buf[4096];
    for (;;) {
        const ssize_t n = read(fd, buf, sizeof(buf));
        if (n > 0) {
            if (!rx_queue(rx, buf, (size_t)n)) {
                fprintf(stderr, "avr-sim: host sent more than %zu bytes the AVR has not read: "
                        "giving up\n", sizeof(rx->pending.data));
                return 0;
            }
            continue;
        }
        if (n < 0 && errno == EINTR) continue;
        if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return 1;
        return 0;  // EOF, EIO (the host side of the pty closed) or another error
    }
}

// ------------------------------------------------------------------ motor and tachometer
typedef struct {
    avr_irq_t* adc0;           // ADC_IRQ_ADC0, in millivolts
    double omega;              // rad/s
    double a;                  // exp(-step/τ), the exact zero-order-hold pole
    avr_cycle_count_t step_cycles;
} Motor;

// Duty (0..1) on a Timer0 output pin: the compare unit's when it drives the pin (COM0x1
// set; Arduino's Timer0 runs fast PWM, high for OCR0x + 1 of 256 counts), else the pin's
// digital level (analogWrite(pin, 0 or 255) is a digitalWrite).
static double timer0_pin_duty(const uint8_t* data, int com_bit, int ocr_addr, int pd_bit) {
    if (data[REG_TCCR0A] & (1u << com_bit)) return (data[ocr_addr] + 1) / 256.0;
    const uint8_t mask = (uint8_t)(1u << pd_bit);
    return (data[REG_DDRD] & mask) && (data[REG_PORTD] & mask) ? 1.0 : 0.0;
}

// The H-bridge output, V: IN1 drives forward, IN2 reverse.
static double bridge_voltage(const uint8_t* data) {
    const double in1 = timer0_pin_duty(data, BIT_COM0A1, REG_OCR0A, PIN_IN1_PD);
    const double in2 = timer0_pin_duty(data, BIT_COM0B1, REG_OCR0B, PIN_IN2_PD);
    return SUPPLY_V * (in1 - in2);
}

// The tachometer voltage on A0 for a speed, in mV, clipped to the ADC's 0..VCC range.
static uint32_t tach_millivolts(double omega) {
    const double mv = (omega / TACH_RAD_S_PER_V + TACH_OFFSET_V) * 1000.0;
    if (!(mv > 0.0)) return 0;
    if (mv > VCC_MV) return VCC_MV;
    return (uint32_t)lround(mv);
}

static avr_cycle_count_t motor_step(avr_t* avr, avr_cycle_count_t when, void* param) {
    Motor* m = (Motor*)param;
    const double u = bridge_voltage(avr->data);
    m->omega = m->a * m->omega + (1.0 - m->a) * PLANT_K * u;
    avr_raise_irq(m->adc0, tach_millivolts(m->omega));
    return when + m->step_cycles;
}

// ------------------------------------------------------------------ tick statistics
// The tick ISR's entries and exits as the interrupt controller sees them: proves the
// 1 kHz tick (period in cycles) and shows how much of the CPU it takes.
typedef struct {
    avr_t* avr;
    uint64_t entries;
    avr_cycle_count_t last_entry, min_period, max_period;
    avr_cycle_count_t busy_total, busy_max;
} TickStats;

static void on_tick_isr(struct avr_irq_t* irq, uint32_t running, void* param) {
    (void)irq;
    TickStats* t = (TickStats*)param;
    const avr_cycle_count_t now = t->avr->cycle;
    if (running) {
        if (t->entries > 0) {
            const avr_cycle_count_t period = now - t->last_entry;
            if (t->entries == 1 || period < t->min_period) t->min_period = period;
            if (period > t->max_period) t->max_period = period;
        }
        t->entries++;
        t->last_entry = now;
    } else if (t->entries > 0) {
        const avr_cycle_count_t busy = now - t->last_entry;
        t->busy_total += busy;
        if (busy > t->busy_max) t->busy_max = busy;
    }
}

// ------------------------------------------------------------------ set-up
typedef struct {
    const char* elf;
    int fd;          // -1: stdin/stdout
    int free_run;
} Options;

static const char USAGE[] = "usage: %s [--free-run] ELF [FD]\n";

static int parse_options(int argc, char** argv, Options* o) {
    o->elf = NULL;
    o->fd = -1;
    o->free_run = 0;
    for (int i = 1; i < argc; ++i) {
        const char* arg = argv[i];
        if (!strcmp(arg, "--free-run")) {
            o->free_run = 1;
        } else if (!o->elf) {
            o->elf = arg;
        } else {
            char* end = NULL;
            const long fd = strtol(arg, &end, 10);
            if (end == arg || *end != '\0' || fd < 0 || o->fd >= 0 ||
                fcntl((int)fd, F_GETFD) < 0) {
                fprintf(stderr, "%s: %s is not an option nor an open file descriptor\n",
                        argv[0], arg);
                fprintf(stderr, USAGE, argv[0]);
                return 0;
            }
            o->fd = (int)fd;
        }
    }
    if (!o->elf) {
        fprintf(stderr, "%s: which ELF? (make -C firmware sketch-uno builds "
                "firmware/build/uno/labkit_rig.elf)\n", argv[0]);
        fprintf(stderr, USAGE, argv[0]);
        return 0;
    }
    return 1;
}

// The ATmega328P at 16 MHz, 5 V, with the ELF in its flash; NULL (and why, on stderr)
// if it cannot be loaded.
static avr_t* load_board(const char* elf) {
    elf_firmware_t fw;
    memset(&fw, 0, sizeof(fw));
    if (access(elf, R_OK) != 0 || elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "avr-sim: cannot read the firmware ELF %s (%s); build it with "
                "make -C firmware sketch-uno\n", elf, errno ? strerror(errno) : "bad ELF");
        return NULL;
    }
    avr_t* avr = avr_make_mcu_by_name(MCU_NAME);
    if (!avr) {
        fprintf(stderr, "avr-sim: this simavr has no %s core\n", MCU_NAME);
        return NULL;
    }
    avr_init(avr);
    avr->log = LOG_ERROR;
    // The sketch's ELF carries no .mmcu section: say what the Uno is.
    fw.frequency = F_CPU_HZ;
    fw.vcc = fw.avcc = fw.aref = VCC_MV;
    avr_load_firmware(avr, &fw);
    avr->frequency = F_CPU_HZ;
    avr->vcc = avr->avcc = avr->aref = VCC_MV;
    return avr;
}

static void connect_uart(avr_t* avr, RxBridge* rx, TxBridge* tx) {
    // No console echo of the serial bytes and no usleep() when the firmware polls UCSR0A:
    // this program paces the simulation itself.
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    rx->uart = find_uart0(avr);
    rx->uart_input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_output, tx);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            on_uart_xon, rx);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            on_uart_xoff, rx);
    avr_cycle_timer_register(avr, uart_byte_cycles(avr), rx_line_tick, rx);
}

static void connect_motor(avr_t* avr, Motor* m) {
    m->adc0 = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
    m->omega = 0.0;
    m->a = exp(-(PLANT_STEP_US * 1e-6) / PLANT_TAU);
    m->step_cycles = avr_usec_to_cycles(avr, PLANT_STEP_US);
    avr_raise_irq(m->adc0, tach_millivolts(0.0));
    avr_cycle_timer_register(avr, m->step_cycles, motor_step, m);
}

static void connect_tick_stats(avr_t* avr, TickStats* t) {
    memset(t, 0, sizeof(*t));
    t->avr = avr;
    avr_irq_t* irq = avr_get_interrupt_irq(avr, TIMER1_COMPA_VECTOR);
    if (irq) avr_irq_register_notify(irq + AVR_INT_IRQ_RUNNING, on_tick_isr, t);
}

static void print_stats(const avr_t* avr, double wall_s, const TickStats* t,
                        const RxBridge* rx, const TxBridge* tx) {
    const double sim_s = (double)avr->cycle / F_CPU_HZ;
    fprintf(stderr,
            "avr-sim stats: sim_s=%.3f wall_s=%.3f sim_mhz=%.2f realtime_pct=%.1f "
            "ticks=%llu tick_hz=%.1f tick_min_us=%.1f tick_max_us=%.1f "
            "isr_mean_us=%.1f isr_max_us=%.1f cpu_in_tick_isr_pct=%.1f "
            "bytes_to_host=%llu bytes_from_host=%llu max_rx_queue=%zu tx_overflowed=%llu "
            "rx_overruns_on_real_uart=%llu\n",
            sim_s, wall_s, wall_s > 0 ? avr->cycle / wall_s / 1e6 : 0.0,
            wall_s > 0 ? 100.0 * sim_s / wall_s : 0.0,
            (unsigned long long)t->entries, sim_s > 0 ? t->entries / sim_s : 0.0,
            t->min_period * 1e6 / F_CPU_HZ, t->max_period * 1e6 / F_CPU_HZ,
            t->entries ? t->busy_total * 1e6 / F_CPU_HZ / t->entries : 0.0,
            t->busy_max * 1e6 / F_CPU_HZ,
            avr->cycle ? 100.0 * t->busy_total / avr->cycle : 0.0,
            (unsigned long long)tx->bytes_out, (unsigned long long)rx->bytes_in,
            rx->max_pending, (unsigned long long)tx->overflowed,
            (unsigned long long)rx->overruns);
}

// ------------------------------------------------------------------ run
// Runs the AVR until the given cycle; 0 if it stopped or crashed.
static int run_until(avr_t* avr, avr_cycle_count_t end) {
    while (avr->cycle < end) {
        const int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "avr-sim: the AVR %s at %.6f s (pc 0x%04x)\n",
                    state == cpu_Crashed ? "crashed" : "stopped",
                    (double)avr->cycle / F_CPU_HZ, (unsigned)avr->pc);
            return 0;
        }
    }
    return 1;
}

// Sleeps while simulated time is ahead of the wall clock by more than the slack.
static void pace(const avr_t* avr, int64_t t0_ns) {
    const int64_t sim_ns = (int64_t)avr_cycles_to_nsec((avr_t*)avr, avr->cycle);
    const int64_t ahead = sim_ns - (mono_ns() - t0_ns);
    if (ahead > 200000) {  // 200 µs: fewer, longer sleeps, still well inside one tick
        struct timespec ts = {(time_t)(ahead / 1000000000LL), (long)(ahead % 1000000000LL)};
        nanosleep(&ts, NULL);  // EINTR: the loop re-checks g_stop
    }
}

int main(int argc, char** argv) {
    Options opt;
    if (!parse_options(argc, argv, &opt)) return 2;
    const int in_fd = opt.fd >= 0 ? opt.fd : 0, out_fd = opt.fd >= 0 ? opt.fd : 1;
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    fcntl(in_fd, F_SETFL, fcntl(in_fd, F_GETFL) | O_NONBLOCK);
    if (out_fd != in_fd) fcntl(out_fd, F_SETFL, fcntl(out_fd, F_GETFL) | O_NONBLOCK);

    avr_global_logger_set(log_to_stderr);
    avr_t* avr = load_board(opt.elf);
    if (!avr) return 1;
    static RxBridge rx;
    static TxBridge tx;
    static Motor motor;
    static TickStats ticks;
    tx.fd = out_fd;
    connect_uart(avr, &rx, &tx);
    connect_motor(avr, &motor);
    connect_tick_stats(avr, &ticks);

    const avr_cycle_count_t slice = avr_usec_to_cycles(avr, SLICE_US);
    const int64_t t0 = mono_ns();
    int status = 0;
    while (!g_stop) {
        if (!run_until(avr, avr->cycle + slice)) { status = 1; break; }
        if (!tx_flush(&tx)) break;            // the host went away
        if (!rx_poll(in_fd, &rx)) break;      // EOF/EIO: the host closed the pty
        if (!opt.free_run) pace(avr, t0);
    }
    print_stats(avr, (mono_ns() - t0) / 1e9, &ticks, &rx, &tx);
    avr_terminate(avr);
    return status;
}
