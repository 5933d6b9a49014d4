// Host build of the labkit board: the portable core (firmware/core) behind a file
// descriptor, for firmware-in-the-loop tests (labkit.rig.firmware.FirmwareRig).
//
//   labkit_board_host [FD]     FD: an inherited pty master (both directions);
//                              without it, reads stdin and writes stdout.
//
// Runs Board::tick at tick_hz in real time on a CLOCK_MONOTONIC schedule (nanosleep),
// reads what has arrived without blocking, writes the board's frames without blocking
// (bytes the fd cannot take yet wait in a user-space buffer that the TxSink reports as
// free space) and closes the loop on a first-order plant stepped exactly per tick:
//   dω/dt = (K·u − ω)/τ,  K = 33 rad/s/V,  τ = 0.02 s,  y = ω.
// Board time (time_us) is the tick's scheduled time on the monotonic clock since
// start, so consecutive SAMPLEs are exactly 1/tick_hz apart. Exits with status 0 on
// EOF/EIO (the host side of the pty closed) or SIGTERM/SIGINT.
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

// A TxSink over a non-blocking fd with a user-space buffer in front of it.
class FdSink : public labkit::TxSink {
public:
    explicit FdSink(int fd) : fd_(fd), len_(0), failed_(false) {}
    size_t available() { return sizeof(buf_) - len_; }
    void write(const uint8_t* data, size_t n) {
        if (n > available()) n = available();
        memcpy(buf_ + len_, data, n);
        len_ += n;
    }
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
    uint8_t buf_[1 << 16];
    size_t len_;
    bool failed_;
};

}  // namespace

int main(int argc, char** argv) {
    int in_fd = 0, out_fd = 1;
    if (argc > 1) {
        char* end = 0;
        const long fd = strtol(argv[1], &end, 10);
        if (end == argv[1] || *end != '\0' || fd < 0 || fcntl(static_cast<int>(fd), F_GETFD) < 0) {
            fprintf(stderr, "usage: %s [FD]  (FD: an open file descriptor, got %s)\n", argv[0],
                    argv[1]);
            return 2;
        }
        in_fd = out_fd = static_cast<int>(fd);
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, 0);
    sigaction(SIGINT, &sa, 0);
    signal(SIGPIPE, SIG_IGN);
    fcntl(in_fd, F_SETFL, fcntl(in_fd, F_GETFL) | O_NONBLOCK);
    if (out_fd != in_fd) fcntl(out_fd, F_SETFL, fcntl(out_fd, F_GETFL) | O_NONBLOCK);

    static FdSink sink(out_fd);
    labkit::BoardConfig config = labkit::default_config();
    config.name = "labkit-fw-host";
    static labkit::Board board(sink, config);

    const int64_t period_ns = 1000000000LL / config.tick_hz;
    const double a = exp(-1.0 / (config.tick_hz * PLANT_TAU));  // exact ZOH step
    double omega = 0.0;
    const int64_t t0 = mono_ns();
    uint64_t k = 0;
    board.boot(0);
    while (!g_stop) {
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
        uint8_t rx[4096];
        bool closed = false;
        for (;;) {
            const ssize_t n = read(in_fd, rx, sizeof(rx));
            if (n > 0) {
                for (ssize_t i = 0; i < n; ++i) board.receive(rx[i], now_us);
                continue;
            }
            if (n < 0 && errno == EINTR) continue;
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
            closed = true;  // EOF, EIO (host closed the pty) or another error
            break;
        }
        if (closed) break;
        const float u = board.tick(static_cast<float>(omega), now_us);
        omega = a * omega + (1.0 - a) * PLANT_K * static_cast<double>(u);
        if (!sink.flush()) break;  // the host went away while we were writing
        ++k;
    }
    return 0;
}
