// Host build of the labkit board: the portable core (firmware/core) behind a file
// descriptor, for firmware-in-the-loop tests (labkit.rig.firmware.FirmwareRig).
//
//   labkit_board_host [--corrupt P] [--seed N] [--unplug-after S] [--log-output] [FD]
//
//   FD                 an inherited pty master (both directions); without it, reads
//                      stdin and writes stdout.
//   --corrupt P        fault injection: each byte the board sends is replaced, with
//                      probability P in [0, 1), by a random byte (seeded, so a run repeats).
//   --seed N           seed of the corruption (default 1).
//   --unplug-after S   fault injection: after S seconds of board time, close FD and exit
//                      (status 0), as if the USB cable were pulled.
//   --log-output       write "OUT <CLOCK_MONOTONIC ns> <volts>" to stderr at every change
//                      of the applied output, stamped when the tick ran: how soon the motor
//                      stopped, measured on the clock the host's tests read.
//
// Runs Board::tick at tick_hz in real time on a CLOCK_MONOTONIC schedule (nanosleep),
// reads what has arrived without blocking, writes the board's frames without blocking
// (bytes the fd cannot take yet wait in a user-space buffer that the TxSink reports as
// free space) and closes the loop on a first-order plant stepped exactly per tick:
//   dω/dt = (K·u − ω)/τ,  K = 33 rad/s/V,  τ = 0.02 s,  y = ω.
// Board time (time_us) is the tick's scheduled time on the monotonic clock since
// start, so consecutive SAMPLEs are exactly 1/tick_hz apart. Exits with status 0 on
// EOF/EIO (the host side of the pty closed), SIGTERM/SIGINT or --unplug-after, and
// with status 2 on a bad command line.
//
// The user-space transmit buffer is 1 MiB (about 40 s of 1 kHz SAMPLEs), not the
// 64 bytes of an AVR: a host stalled by a loaded machine must not lose frames in the
// firmware-in-the-loop soak; the drop-and-count path is tested in firmware/test.
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "labkit_core.h"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

const double PLANT_K = 33.0;     // rad/s per V
const double PLANT_TAU = 0.02;   // s

int64_t mono_ns() {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

// Seeded byte corruption of the board->host stream (xorshift64*, no libc rand state).
class Corruptor {
public:
    Corruptor() : p_(0.0), state_(1) {}
    void configure(double probability, uint64_t seed) {
        p_ = probability;
        state_ = seed * 0x9E3779B97F4A7C15ULL + 1;  // never 0
    }
    void apply(uint8_t* data, size_t n) {
        if (p_ <= 0.0) return;
        for (size_t i = 0; i < n; ++i) {
            if (uniform() < p_) data[i] = static_cast<uint8_t>(next() >> 56);
        }
    }

private:
    uint64_t next() {
        state_ ^= state_ >> 12;
        state_ ^= state_ << 25;
        state_ ^= state_ >> 27;
        return state_ * 0x2545F4914F6CDD1DULL;
    }
    double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }

    double p_;
    uint64_t state_;
};

// A TxSink over a non-blocking fd with a user-space buffer in front of it.
class FdSink : public labkit::TxSink {
public:
    explicit FdSink(int fd) : fd_(fd), len_(0), failed_(false) {}
    size_t available() { return sizeof(buf_) - len_; }
    void write(const uint8_t* data, size_t n) {
        if (n > available()) n = available();
        memcpy(buf_ + len_, data, n);
        corruptor.apply(buf_ + len_, n);  // on the wire, after the board framed it
        len_ += n;
    }
    Corruptor corruptor;
    // Writes what the fd takes now; false once the fd is gone.
    bool flush() {
        while (len_ > 0 && !failed_) {
            const ssize_t w = ::write(fd_, buf_, len_);
            if (w > 0) {
                memmove(buf_, buf_ + w, len_ - static_cast<size_t>(w));
                len_ -= static_cast<size_t>(w);
            } else if (w < 0 && errno == EINTR) {
                continue;
            } else if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
                break;
            } else {
                failed_ = true;
            }
        }
        return !failed_;
    }

private:
    int fd_;
    uint8_t buf_[1 << 20];
    size_t len_;
    bool failed_;
};

struct Options {
    int fd;               // -1: stdin/stdout
    double corrupt;       // probability per byte, [0, 1)
    unsigned long seed;
    double unplug_after;  // seconds of board time, < 0: never
    bool log_output;
};

const char USAGE[] =
    "usage: %s [--corrupt P] [--seed N] [--unplug-after S] [--log-output] [FD]\n";

bool parse_double(const char* text, double* out) {
    char* end = 0;
    *out = strtod(text, &end);
    return end != text && *end == '\0' && isfinite(*out);
}

// Parses the command line; on an error prints what is wrong (and the usage) and
// returns false.
bool parse_options(int argc, char** argv, Options* o) {
    o->fd = -1;
    o->corrupt = 0.0;
    o->seed = 1;
    o->unplug_after = -1.0;
    o->log_output = false;
    for (int i = 1; i < argc; ++i) {
        const char* arg = argv[i];
        if (!strcmp(arg, "--log-output")) {
            o->log_output = true;
            continue;
        }
        const bool takes_value = !strcmp(arg, "--corrupt") || !strcmp(arg, "--seed") ||
                                 !strcmp(arg, "--unplug-after");
        if (takes_value && i + 1 >= argc) {
            fprintf(stderr, "%s: %s needs a value\n", argv[0], arg);
            fprintf(stderr, USAGE, argv[0]);
            return false;
        }
        const char* value = takes_value ? argv[++i] : 0;
        double x = 0.0;
        if (!strcmp(arg, "--corrupt")) {
            if (!parse_double(value, &x) || x < 0.0 || x >= 1.0) {
                fprintf(stderr, "%s: --corrupt must be a probability in [0, 1), got %s\n",
                        argv[0], value);
                return false;
            }
            o->corrupt = x;
        } else if (!strcmp(arg, "--seed")) {
            char* end = 0;
            o->seed = strtoul(value, &end, 10);
            if (end == value || *end != '\0' || value[0] == '-') {
                fprintf(stderr, "%s: --seed must be a non-negative integer, got %s\n", argv[0],
                        value);
                return false;
            }
        } else if (!strcmp(arg, "--unplug-after")) {
            if (!parse_double(value, &x) || x < 0.0) {
                fprintf(stderr, "%s: --unplug-after must be >= 0 seconds, got %s\n", argv[0],
                        value);
                return false;
            }
            o->unplug_after = x;
        } else {
            char* end = 0;
            const long fd = strtol(arg, &end, 10);
            if (end == arg || *end != '\0' || fd < 0 || o->fd >= 0 ||
                fcntl(static_cast<int>(fd), F_GETFD) < 0) {
                fprintf(stderr, "%s: %s is not an option nor an open file descriptor\n", argv[0],
                        arg);
                fprintf(stderr, USAGE, argv[0]);
                return false;
            }
            o->fd = static_cast<int>(fd);
        }
    }
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    Options opt;
    if (!parse_options(argc, argv, &opt)) return 2;
    int in_fd = 0, out_fd = 1;
    if (opt.fd >= 0) in_fd = out_fd = opt.fd;
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, 0);
    sigaction(SIGINT, &sa, 0);
    signal(SIGPIPE, SIG_IGN);
    fcntl(in_fd, F_SETFL, fcntl(in_fd, F_GETFL) | O_NONBLOCK);
    if (out_fd != in_fd) fcntl(out_fd, F_SETFL, fcntl(out_fd, F_GETFL) | O_NONBLOCK);

    static FdSink sink(out_fd);
    sink.corruptor.configure(opt.corrupt, opt.seed);
    labkit::BoardConfig config = labkit::default_config();
    config.name = "labkit-fw-host";
    static labkit::Board board(sink, config);

    const int64_t period_ns = 1000000000LL / config.tick_hz;
    const uint64_t unplug_tick = opt.unplug_after < 0.0 ? UINT64_MAX
        : static_cast<uint64_t>(opt.unplug_after * config.tick_hz + 0.5);
    const double a = exp(-1.0 / (config.tick_hz * PLANT_TAU));  // exact ZOH step
    double omega = 0.0;
    float last_u = 0.0f;
    const int64_t t0 = mono_ns();
    uint64_t k = 0;
    board.boot(0);
    while (!g_stop) {
        if (k >= unplug_tick) {
            close(in_fd);  // the host's next read fails, as on a pulled cable
            if (out_fd != in_fd) close(out_fd);
            return 0;
        }
        const int64_t due = t0 + static_cast<int64_t>(k) * period_ns;
        const int64_t wait = due - mono_ns();
        if (wait > 0) {
            struct timespec ts;
            ts.tv_sec = static_cast<time_t>(wait / 1000000000LL);
            ts.tv_nsec = static_cast<long>(wait % 1000000000LL);
            nanosleep(&ts, 0);  // EINTR: the loop re-checks g_stop and the time
            continue;
        }
        const uint32_t now_us = static_cast<uint32_t>((due - t0) / 1000);
        // Bytes are stamped with the time they are read, not with the tick being caught
        // up on: after this process was descheduled, the ticks it replays back to back
        // must not see the host as silent (a false watchdog trip); a real board's bytes
        // arrive between ticks.
        const uint32_t rx_us = static_cast<uint32_t>((mono_ns() - t0) / 1000);
        uint8_t rx[4096];
        bool closed = false;
        for (;;) {
            const ssize_t n = read(in_fd, rx, sizeof(rx));
            if (n > 0) {
                for (ssize_t i = 0; i < n; ++i) board.receive(rx[i], rx_us);
                continue;
            }
            if (n < 0 && errno == EINTR) continue;
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
            closed = true;  // EOF, EIO (host closed the pty) or another error
            break;
        }
        if (closed) break;
        const float u = board.tick(static_cast<float>(omega), now_us);
        if (opt.log_output && u != last_u) {
            fprintf(stderr, "OUT %lld %.9g\n", static_cast<long long>(mono_ns()),
                    static_cast<double>(u));
            fflush(stderr);
            last_u = u;
        }
        omega = a * omega + (1.0 - a) * PLANT_K * static_cast<double>(u);
        if (!sink.flush()) break;  // the host went away while we were writing
        ++k;
    }
    return 0;
}
