// Host tests of the portable core: plain asserts, no framework.
//   make -C firmware test
#undef NDEBUG
#include <assert.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <vector>

#include "labkit_core.h"
#include "pid_vectors.h"
#include "protocol_vectors.h"
#include "relay_vectors.h"
#include "state_feedback_vectors.h"
#include "sweep_vectors.h"

using namespace labkit;

static int g_checks = 0;
#define CHECK(cond) do { ++g_checks; assert(cond); } while (0)

// ---------------------------------------------------------------- helpers

// A transmit buffer of fixed capacity, drained by the test (like Serial's 64 bytes).
struct FakeSink : TxSink {
    size_t capacity;
    std::vector<uint8_t> pending;  // written, not yet drained
    explicit FakeSink(size_t cap = 1 << 20) : capacity(cap) {}
    size_t available() { return capacity - pending.size(); }
    void write(const uint8_t* d, size_t n) {
        assert(n <= available());  // the core never writes more than fits
        pending.insert(pending.end(), d, d + n);
    }
    // Decodes and removes everything written so far.
    std::vector<Frame> drain() {
        std::vector<Frame> out;
        FrameDecoder dec;
        Frame f;
        for (size_t i = 0; i < pending.size(); ++i) {
            if (dec.feed(pending[i], f)) out.push_back(f);
        }
        assert(dec.rejected() == 0);
        pending.clear();
        return out;
    }
};

static std::vector<uint8_t> wire(uint8_t type, uint16_t seq, const uint8_t* body, size_t n) {
    uint8_t buf[MAX_WIRE];
    const size_t len = encode_frame(type, seq, body, n, buf, sizeof buf);
    assert(len > 0);
    return std::vector<uint8_t>(buf, buf + len);
}

static uint16_t g_host_seq = 0;

static void send_to(Board& b, uint8_t type, const uint8_t* body, size_t n, uint32_t now) {
    std::vector<uint8_t> w = wire(type, g_host_seq++, body, n);
    for (size_t i = 0; i < w.size(); ++i) b.receive(w[i], now);
}
static void send_to(Board& b, uint8_t type, uint32_t now) { send_to(b, type, 0, 0, now); }
static void send_u8(Board& b, uint8_t type, uint8_t v, uint32_t now) { send_to(b, type, &v, 1, now); }
static void send_f32(Board& b, uint8_t type, float v, uint32_t now) {
    uint8_t body[4];
    put_f32(body, v);
    send_to(b, type, body, 4, now);
}
static void send_stream(Board& b, uint8_t on, uint16_t dec, uint32_t now) {
    uint8_t body[3] = {on, 0, 0};
    put_u16(body + 1, dec);
    send_to(b, MSG_STREAM, body, 3, now);
}
static void send_gains(Board& b, float kp, float ki, float kd, float n, float lo, float hi,
                       uint8_t aw, uint32_t now) {
    uint8_t body[25];
    put_f32(body, kp); put_f32(body + 4, ki); put_f32(body + 8, kd);
    put_f32(body + 12, n); put_f32(body + 16, lo); put_f32(body + 20, hi);
    body[24] = aw;
    send_to(b, MSG_SET_GAINS, body, 25, now);
}

// Expects exactly one ACK of `type` with `status` among the drained frames.
static void expect_ack(FakeSink& s, uint8_t type, uint8_t status) {
    std::vector<Frame> fs = s.drain();
    CHECK(fs.size() == 1);
    CHECK(fs[0].type == MSG_ACK);
    CHECK(fs[0].body[0] == type);
    CHECK(fs[0].body[1] == status);
}

static uint32_t g_rng = 12345;
static uint32_t rnd() { g_rng = g_rng * 1664525u + 1013904223u; return g_rng >> 8; }

// ---------------------------------------------------------------- CRC and COBS

static void test_crc() {
    const char* s = "123456789";
    CHECK(crc16(reinterpret_cast<const uint8_t*>(s), 9) == 0x29B1);
    CHECK(crc16(reinterpret_cast<const uint8_t*>(PV_CRC_INPUT), strlen(PV_CRC_INPUT)) ==
          PV_CRC_VALUE);
    CHECK(crc16(0, 0) == 0xFFFF);
    for (int i = 0; i < PV_FRAME_COUNT; ++i) {
        CHECK(crc16(PV_FRAMES[i].payload, PV_FRAMES[i].payload_len) == PV_FRAMES[i].crc);
    }
}

static void test_cobs_vectors() {
    uint8_t buf[600];
    for (int i = 0; i < PV_COBS_COUNT; ++i) {
        const PvCobs& c = PV_COBS[i];
        const size_t n = cobs_encode(c.raw, c.raw_len, buf, sizeof buf);
        CHECK(n == c.enc_len);
        CHECK(memcmp(buf, c.enc, n) == 0);
        const int m = cobs_decode(c.enc, c.enc_len, buf, sizeof buf);
        CHECK(m == static_cast<int>(c.raw_len));
        CHECK(memcmp(buf, c.raw, c.raw_len) == 0);
    }
}

static void test_cobs_roundtrip_and_errors() {
    uint8_t in[700], enc[720], out[700];
    for (int trial = 0; trial < 3000; ++trial) {
        const size_t len = rnd() % 600;
        const int zero_bias = rnd() % 4;  // 0: many zeros ... 3: few
        for (size_t i = 0; i < len; ++i) {
            in[i] = (rnd() % (1 + zero_bias * 40) == 0) ? 0 : static_cast<uint8_t>(rnd());
        }
        const size_t n = cobs_encode(in, len, enc, sizeof enc);
        CHECK(n > 0 && n <= cobs_max_encoded(len));
        for (size_t i = 0; i < n; ++i) CHECK(enc[i] != 0);
        CHECK(cobs_decode(enc, n, out, sizeof out) == static_cast<int>(len));
        CHECK(memcmp(in, out, len) == 0);
    }
    const uint8_t past_end[] = {0x05, 0x11, 0x22};
    CHECK(cobs_decode(past_end, sizeof past_end, out, sizeof out) == -1);
    const uint8_t zero_inside[] = {0x03, 0x11, 0x00};
    CHECK(cobs_decode(zero_inside, sizeof zero_inside, out, sizeof out) == -1);
    const uint8_t zero_code[] = {0x00};
    CHECK(cobs_decode(zero_code, 1, out, sizeof out) == -1);
    const uint8_t ok[] = {0x03, 0x11, 0x22, 0x02, 0x33};
    CHECK(cobs_decode(ok, sizeof ok, out, 3) == -1);  // output too small
    CHECK(cobs_encode(in, 10, enc, 10) == 0);           // output too small
}

// ---------------------------------------------------------------- frames

static void test_protocol_vectors() {
    for (int i = 0; i < PV_FRAME_COUNT; ++i) {
        const PvFrame& v = PV_FRAMES[i];
        CHECK(v.payload[0] == v.type);
        CHECK(get_u16(v.payload + 1) == v.seq);
        CHECK(body_length(v.type) == static_cast<int>(v.payload_len - HEADER_LEN));
        uint8_t buf[MAX_WIRE];
        const size_t n = encode_frame(v.type, v.seq, v.payload + HEADER_LEN,
                                      v.payload_len - HEADER_LEN, buf, sizeof buf);
        CHECK(n == v.wire_len);
        CHECK(memcmp(buf, v.wire, n) == 0);
        Frame f;
        CHECK(decode_frame(v.wire, v.wire_len - 1, f) == DECODE_OK);
        CHECK(f.type == v.type && f.seq == v.seq);
        CHECK(f.body_len == v.payload_len - HEADER_LEN);
        CHECK(memcmp(f.body, v.payload + HEADER_LEN, f.body_len) == 0);
        FrameDecoder dec;  // byte by byte, too
        int got = 0;
        for (size_t k = 0; k < v.wire_len; ++k) got += dec.feed(v.wire[k], f);
        CHECK(got == 1 && dec.rejected() == 0 && f.seq == v.seq);
    }
    for (int i = 0; i < PV_FIELD_COUNT; ++i) {
        const PvField& fd = PV_FIELDS[i];
        const uint8_t* body = PV_FRAMES[fd.frame].payload + HEADER_LEN + fd.offset;
        switch (fd.kind) {
            case 'b': CHECK(body[0] == fd.num); break;
            case 'h': CHECK(get_u16(body) == fd.num); break;
            case 'w': CHECK(get_u32(body) == fd.num); break;
            case 'f': CHECK(static_cast<double>(get_f32(body)) == fd.num); break;
            case 's': {
                char name[INFO_NAME_LEN + 1];
                memcpy(name, body, INFO_NAME_LEN);
                name[INFO_NAME_LEN] = 0;
                CHECK(strcmp(name, fd.text) == 0);
                break;
            }
            default: CHECK(false);
        }
    }
}

static void test_frame_roundtrip() {
    const uint8_t types[] = {0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x09, 0x0A,
                             0x0B, 0x0C, 0x0D, 0x0E, 0x81, 0x82, 0x83, 0x84, 0x85, 0x86};
    for (int trial = 0; trial < 2000; ++trial) {
        const uint8_t type = types[rnd() % sizeof types];
        const size_t n = static_cast<size_t>(body_length(type));
        uint8_t body[MAX_BODY];
        for (size_t i = 0; i < n; ++i) body[i] = (rnd() % 3 == 0) ? 0 : static_cast<uint8_t>(rnd());
        const uint16_t seq = static_cast<uint16_t>(rnd());
        std::vector<uint8_t> w = wire(type, seq, body, n);
        CHECK(w.back() == 0);
        for (size_t i = 0; i + 1 < w.size(); ++i) CHECK(w[i] != 0);
        Frame f;
        CHECK(decode_frame(&w[0], w.size() - 1, f) == DECODE_OK);
        CHECK(f.type == type && f.seq == seq && f.body_len == n);
        CHECK(memcmp(f.body, body, n) == 0);
    }
    uint8_t big[MAX_BODY + 1] = {0};
    uint8_t buf[MAX_WIRE + 8];
    CHECK(encode_frame(0x05, 0, big, MAX_BODY + 1, buf, sizeof buf) == 0);
    CHECK(encode_frame(0x05, 0, big, MAX_BODY, buf, sizeof buf) <= MAX_WIRE);
}

static void test_decoder_resync() {
    FrameDecoder dec;
    Frame f;
    int accepted = 0;
    const uint8_t token[4] = {1, 2, 3, 4};
    std::vector<uint8_t> good = wire(MSG_PING, 7, token, 4);

    // Garbage without delimiter, then a frame: the garbage merges with the frame's
    // first block and is rejected at its 0x00; the next frame is accepted.
    const uint8_t garbage[] = {0x13, 0x37, 0xff, 0x42};
    for (size_t i = 0; i < sizeof garbage; ++i) accepted += dec.feed(garbage[i], f);
    for (size_t i = 0; i < good.size(); ++i) accepted += dec.feed(good[i], f);
    CHECK(accepted == 0 && dec.rejected() == 1);
    for (size_t i = 0; i < good.size(); ++i) accepted += dec.feed(good[i], f);
    CHECK(accepted == 1 && dec.rejected() == 1 && f.type == MSG_PING && f.seq == 7);

    // Empty blocks (a host flushing with 0x00) are ignored, not counted.
    accepted = 0;
    for (int i = 0; i < 5; ++i) accepted += dec.feed(0x00, f);
    CHECK(accepted == 0 && dec.rejected() == 1);

    // Every single-byte corruption (non-zero XOR, not creating a 0x00) is rejected
    // and the next frame is accepted.
    for (size_t pos = 0; pos + 1 < good.size(); ++pos) {
        for (int x = 1; x < 256; x += 17) {
            std::vector<uint8_t> bad = good;
            bad[pos] = static_cast<uint8_t>(bad[pos] ^ x);
            if (bad[pos] == 0) continue;
            const uint16_t before = dec.rejected();
            accepted = 0;
            for (size_t i = 0; i < bad.size(); ++i) accepted += dec.feed(bad[i], f);
            CHECK(accepted == 0 && dec.rejected() == before + 1);
            for (size_t i = 0; i < good.size(); ++i) accepted += dec.feed(good[i], f);
            CHECK(accepted == 1);
        }
    }

    // Overlong block: counted once, then resync.
    FrameDecoder d2;
    accepted = 0;
    for (int i = 0; i < 500; ++i) accepted += d2.feed(0x55, f);
    accepted += d2.feed(0x00, f);
    CHECK(accepted == 0 && d2.rejected() == 1);
    for (size_t i = 0; i < good.size(); ++i) accepted += d2.feed(good[i], f);
    CHECK(accepted == 1 && d2.rejected() == 1);

    // Valid CRC but the wrong body length for its type, and an unknown type.
    FrameDecoder d3;
    const uint8_t three[3] = {1, 2, 3};
    std::vector<uint8_t> short_ping = wire(MSG_PING, 1, three, 3);
    std::vector<uint8_t> unknown = wire(0x42, 1, three, 3);
    accepted = 0;
    for (size_t i = 0; i < short_ping.size(); ++i) accepted += d3.feed(short_ping[i], f);
    for (size_t i = 0; i < unknown.size(); ++i) accepted += d3.feed(unknown[i], f);
    CHECK(accepted == 0 && d3.rejected() == 2);
    Frame g;
    CHECK(decode_frame(&short_ping[0], short_ping.size() - 1, g) == DECODE_BAD_LENGTH);
    std::vector<uint8_t> crc_bad = good;
    crc_bad[crc_bad.size() - 2] ^= 0x01;  // last CRC byte (non-zero either way here)
    if (crc_bad[crc_bad.size() - 2] != 0) {
        CHECK(decode_frame(&crc_bad[0], crc_bad.size() - 1, g) == DECODE_BAD_CRC);
    }

    // Noisy link: 1 % of bytes corrupted over 3000 frames; nothing wrong is accepted.
    FrameDecoder d4;
    int sent = 0, ok = 0, wrong = 0;
    for (int k = 0; k < 3000; ++k) {
        uint8_t body[17];
        for (int i = 0; i < 17; ++i) body[i] = static_cast<uint8_t>(rnd());
        std::vector<uint8_t> w = wire(MSG_SAMPLE, static_cast<uint16_t>(k), body, 17);
        ++sent;
        for (size_t i = 0; i < w.size(); ++i) {
            uint8_t byte = w[i];
            if (rnd() % 100 == 0) byte = static_cast<uint8_t>(rnd());
            if (d4.feed(byte, f)) {
                if (f.type == MSG_SAMPLE && f.seq == k && memcmp(f.body, body, 17) == 0) ++ok;
                else ++wrong;
            }
        }
    }
    CHECK(wrong == 0);
    CHECK(ok > sent * 70 / 100 && ok < sent);
    CHECK(d4.rejected() > 0);
    printf("  noisy link: %d/%d frames accepted, %u rejected, 0 wrong\n", ok, sent,
           static_cast<unsigned>(d4.rejected()));
}

// ---------------------------------------------------------------- PID

static double g_pid_max_abs = 0, g_pid_max_rel = 0;

static void test_pid_vectors() {
    for (int k = 0; k < PID_CASE_COUNT; ++k) {
        const PidCase& c = PID_CASES[k];
        Pid<double> pd;
        pd.configure(c.kp, c.ki, c.kd, c.N, c.Ts, c.has_min, c.u_min, c.has_max, c.u_max,
                     c.clamp);
        CHECK(pd.a() == c.a && pd.c() == c.c);  // PID.discretization, bit for bit
        Pid<float> pf;
        pf.configure(static_cast<float>(c.kp), static_cast<float>(c.ki),
                     static_cast<float>(c.kd), static_cast<float>(c.N),
                     static_cast<float>(c.Ts), c.has_min, static_cast<float>(c.u_min),
                     c.has_max, static_cast<float>(c.u_max), c.clamp);
        double scale = 1.0;
        for (int i = 0; i < c.n; ++i) scale = fmax(scale, fabs(c.outputs[i]));
        double case_max = 0;
        for (int i = 0; i < c.n; ++i) {
            const double u = pd.update(c.errors[i]);
            if (u != c.outputs[i]) {
                fprintf(stderr, "PID case %s tick %d: %.17g != %.17g\n", c.name, i, u,
                        c.outputs[i]);
            }
            CHECK(u == c.outputs[i]);  // double: bit for bit with labkit's float64
            const double uf = pf.update(static_cast<float>(c.errors[i]));
            const double diff = fabs(uf - c.outputs[i]);
            case_max = fmax(case_max, diff);
            g_pid_max_rel = fmax(g_pid_max_rel, diff / scale);
        }
        g_pid_max_abs = fmax(g_pid_max_abs, case_max);
        CHECK(case_max <= 1e-5 * scale);  // float32 (the board) vs float64 (labkit)
    }
    printf("  PID: %d cases bit-for-bit in double; float32 max |du| = %.3g "
           "(max relative to case range %.3g)\n", PID_CASE_COUNT, g_pid_max_abs, g_pid_max_rel);
}

static void test_pid_antiwindup() {
    // Clamp holds the integrator while saturated and pushed further; none does not.
    Pid<double> clamp, none;
    clamp.configure(1.0, 100.0, 0.0, 0.0, 1e-3, true, -1.0, true, 1.0, true);
    none.configure(1.0, 100.0, 0.0, 0.0, 1e-3, true, -1.0, true, 1.0, false);
    bool sat = false;
    for (int i = 0; i < 100; ++i) { clamp.update(5.0, &sat); none.update(5.0); }
    CHECK(sat);
    CHECK(clamp.integral() == 0.0);
    CHECK(none.integral() > 49.0);
    // Leaving saturation: the clamped one responds at once, the wound-up one does not.
    CHECK(clamp.update(-0.5) < 0.0);
    CHECK(none.update(-0.5) == 1.0);
}

// ---------------------------------------------------------------- state feedback

static double g_sf_max_rel = 0;
static int g_sf_samples = 0;

template <typename T>
static void configure_sf(StateFeedback<T>& law, const StateFeedbackCase& c) {
    T ad[9], bd[3], cc[3], k[3], l[3];
    for (int i = 0; i < 9; ++i) ad[i] = static_cast<T>(c.ad[i]);
    for (int i = 0; i < 3; ++i) {
        bd[i] = static_cast<T>(c.bd[i]);
        cc[i] = static_cast<T>(c.c[i]);
        k[i] = static_cast<T>(c.k[i]);
        l[i] = static_cast<T>(c.l[i]);
    }
    law.configure(c.n, ad, bd, cc, k, static_cast<T>(c.ki), l, static_cast<T>(c.Ts), c.has_min,
                  static_cast<T>(c.u_min), c.has_max, static_cast<T>(c.u_max), c.clamp);
}

static void test_state_feedback_vectors() {
    for (int k = 0; k < STATE_FEEDBACK_CASE_COUNT; ++k) {
        const StateFeedbackCase& c = STATE_FEEDBACK_CASES[k];
        StateFeedback<double> ld;
        StateFeedback<float> lf;
        configure_sf(ld, c);
        configure_sf(lf, c);
        CHECK(ld.n() == c.n && ld.coefficients_finite() && lf.coefficients_finite());
        double scale = 1.0;
        for (int i = 0; i < c.steps; ++i) scale = fmax(scale, fabs(c.u[i]));
        double case_max = 0;
        for (int i = 0; i < c.steps; ++i) {
            const double u = ld.update(c.r[i], c.y[i]);
            if (u != c.u[i]) {
                fprintf(stderr, "state-feedback case %s tick %d: %.17g != %.17g\n", c.name, i,
                        u, c.u[i]);
            }
            CHECK(u == c.u[i]);  // double: bit for bit with labkit's float64
            ++g_sf_samples;
            // r and y are float32-exact, so the float law gets the same inputs.
            const double uf = lf.update(static_cast<float>(c.r[i]), static_cast<float>(c.y[i]));
            case_max = fmax(case_max, fabs(uf - c.u[i]));
        }
        CHECK(ld.integral() == c.final_integral);
        for (int i = 0; i < c.n; ++i) CHECK(ld.estimate(i) == c.final_estimate[i]);
        CHECK(ld.state_finite() && lf.state_finite());
        g_sf_max_rel = fmax(g_sf_max_rel, case_max / scale);
        CHECK(case_max <= 1e-5 * scale);  // float32 (the board) vs float64 (labkit)
    }
    printf("  state feedback: %d cases, %d samples bit-for-bit in double; float32 max |du| "
           "relative to case range %.3g\n", STATE_FEEDBACK_CASE_COUNT, g_sf_samples,
           g_sf_max_rel);
}

static void test_state_feedback_clamp_and_reset() {
    // One state, Ad = 1 (an integrator plant), no observer: the clamp holds I at a limit.
    const double ad[1] = {1.0}, bd[1] = {0.0}, c[1] = {1.0}, k[1] = {0.0}, l[1] = {0.0};
    StateFeedback<double> clamp, none;
    clamp.configure(1, ad, bd, c, k, 100.0, l, 1e-3, true, -1.0, true, 1.0, true);
    none.configure(1, ad, bd, c, k, 100.0, l, 1e-3, true, -1.0, true, 1.0, false);
    bool sat = false;
    for (int i = 0; i < 100; ++i) { clamp.update(5.0, 0.0, &sat); none.update(5.0, 0.0); }
    CHECK(sat);
    CHECK(clamp.integral() == 1.5);  // held one step past the limit
    CHECK(none.integral() > 49.0);
    for (int i = 0; i < 2; ++i) { clamp.update(-5.0, 0.0); none.update(-5.0, 0.0); }
    CHECK(clamp.update(-5.0, 0.0) == 0.5);  // off the limit within three ticks
    CHECK(none.update(-5.0, 0.0) == 1.0);   // still wound up
    clamp.reset();
    CHECK(clamp.integral() == 0.0 && clamp.estimate(0) == 0.0);
    // Coefficients that overflow float are not finite there.
    const float big[1] = {3e38f}, fa[1] = {1.0f}, fz[1] = {0.0f};
    StateFeedback<float> f;
    f.configure(1, fa, fz, fa, fz, 3e38f, fz, 10.0f, false, 0.0f, false, 0.0f, true);
    CHECK(!f.coefficients_finite());  // ki*Ts = inf
    f.configure(1, fa, fz, fa, big, 1.0f, fz, 1e-3f, false, 0.0f, false, 0.0f, true);
    CHECK(f.coefficients_finite());
}

// ---------------------------------------------------------------- board

static BoardConfig cfg_named(const char* name) {
    BoardConfig c = default_config();
    c.name = name;
    return c;
}

static const PvFrame* pv_frame(const char* name) {
    for (int i = 0; i < PV_FRAME_COUNT; ++i) {
        if (strcmp(PV_FRAMES[i].name, name) == 0) return &PV_FRAMES[i];
    }
    return 0;
}

static void test_board_info_and_ping() {
    FakeSink s;
    Board b(s, cfg_named("labkit-virtual"));
    b.boot(0);
    const PvFrame* info = pv_frame("info");
    if (info) {  // the board's boot INFO is byte for byte the shared vector
        CHECK(s.pending.size() == info->wire_len);
        CHECK(memcmp(&s.pending[0], info->wire, info->wire_len) == 0);
    }
    std::vector<Frame> fs = s.drain();
    CHECK(fs.size() == 1 && fs[0].type == MSG_INFO && fs[0].seq == 0);
    CHECK(fs[0].body[0] == PROTOCOL_MAJOR && fs[0].body[1] == PROTOCOL_MINOR);
    CHECK(get_u16(fs[0].body + 2) == 1000 && fs[0].body[4] == 0);

    BoardConfig ce = cfg_named("labkit-uno-16chr");  // exactly 16 characters, no NUL
    ce.tick_hz = 500;
    ce.sensor = 1;
    FakeSink s2;
    Board b2(s2, ce);
    b2.boot(0);
    s2.drain();
    send_to(b2, MSG_HELLO, 10);  // HELLO -> INFO again (seq 1)
    const PvFrame* info_enc = pv_frame("info_encoder");
    if (info_enc) {
        CHECK(s2.pending.size() == info_enc->wire_len);
        CHECK(memcmp(&s2.pending[0], info_enc->wire, info_enc->wire_len) == 0);
    }
    fs = s2.drain();
    CHECK(fs.size() == 1 && fs[0].type == MSG_INFO && fs[0].seq == 1);

    // The shared host frames drive the board; PING answers PONG with the token.
    const PvFrame* ping = pv_frame("ping");
    if (ping) {
        for (size_t i = 0; i < ping->wire_len; ++i) b.receive(ping->wire[i], 100);
        fs = s.drain();
        CHECK(fs.size() == 1 && fs[0].type == MSG_PONG);
        CHECK(get_u32(fs[0].body) == 3735928559u);
    }
    const uint8_t tok[4] = {0x04, 0x03, 0x02, 0x01};
    send_to(b, MSG_PING, tok, 4, 200);
    fs = s.drain();
    CHECK(fs.size() == 1 && fs[0].type == MSG_PONG && get_u32(fs[0].body) == 0x01020304u);
    CHECK(b.rx_bad() == 0);
}

static void test_board_open_loop_and_stop() {
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    CHECK(b.mode() == MODE_OFF && b.tick(1.0f, 1000) == 0.0f);
    CHECK(b.flags() == FLAG_STOPPED);
    send_u8(b, MSG_SET_MODE, MODE_RELAY, 1000);  // relay mode before SET_RELAY
    expect_ack(s, MSG_SET_MODE, ACK_BAD_VALUE);
    send_u8(b, MSG_SET_MODE, 4, 1000);           // no such mode
    expect_ack(s, MSG_SET_MODE, ACK_BAD_VALUE);
    send_u8(b, MSG_SET_MODE, MODE_OPEN_LOOP, 1000);
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    send_f32(b, MSG_SET_VOLTAGE, 6.5f, 1000);
    expect_ack(s, MSG_SET_VOLTAGE, ACK_OK);
    CHECK(b.tick(0.0f, 2000) == 6.5f && b.flags() == 0);
    send_f32(b, MSG_SET_VOLTAGE, 20.0f, 2000);
    expect_ack(s, MSG_SET_VOLTAGE, ACK_OK);
    CHECK(b.tick(0.0f, 3000) == 12.0f && (b.flags() & FLAG_SATURATED));
    send_f32(b, MSG_SET_VOLTAGE, NAN, 3000);
    expect_ack(s, MSG_SET_VOLTAGE, ACK_BAD_VALUE);
    send_f32(b, MSG_SET_REFERENCE, INFINITY, 3000);
    expect_ack(s, MSG_SET_REFERENCE, ACK_BAD_VALUE);
    send_to(b, MSG_STOP, 3000);
    expect_ack(s, MSG_STOP, ACK_OK);
    CHECK(b.mode() == MODE_OFF && b.tick(0.0f, 4000) == 0.0f);
    // After STOP the open-loop setpoint is gone: re-entering open loop gives 0 V.
    send_u8(b, MSG_SET_MODE, MODE_OPEN_LOOP, 4000);
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    CHECK(b.tick(0.0f, 5000) == 0.0f);
}

static void test_board_watchdog() {
    FakeSink s;
    Board b(s, default_config());
    const uint32_t t0 = 0xFFFFFFFFu - 100000u;  // the board clock wraps during the test
    b.boot(t0);
    s.drain();
    // A board left alone after boot latches too (PROTOCOL.md: no valid host frame for
    // 200 ms), even in mode off; the host clears it before driving.
    CHECK(b.tick(0.0f, t0 + 199999u) == 0.0f && !b.watchdog_latched());
    CHECK(b.tick(0.0f, t0 + 200000u) == 0.0f && b.watchdog_latched());
    std::vector<Frame> st = s.drain();
    CHECK(st.size() == 1 && st[0].type == MSG_STATUS);
    const uint32_t t1 = t0 + 1000000u;
    send_u8(b, MSG_SET_MODE, MODE_OPEN_LOOP, t1);
    expect_ack(s, MSG_SET_MODE, ACK_REFUSED);
    send_to(b, MSG_CLEAR_WATCHDOG, t1);
    expect_ack(s, MSG_CLEAR_WATCHDOG, ACK_OK);
    send_u8(b, MSG_SET_MODE, MODE_OPEN_LOOP, t1);
    send_f32(b, MSG_SET_VOLTAGE, 3.0f, t1);
    s.drain();
    // Commands every 150 ms keep it alive for 3 s.
    uint32_t t = t1;
    uint32_t last = t1;
    for (int ms = 1; ms <= 3000; ++ms) {
        t = t1 + 1000u * ms;
        if (ms % 150 == 0) { send_to(b, MSG_PING, (const uint8_t*)"abcd", 4, t); last = t; }
        CHECK(b.tick(0.0f, t) == 3.0f);
    }
    CHECK(!b.watchdog_latched());
    s.drain();
    // Exactly 200 ms after the last valid frame it fires.
    CHECK(b.tick(0.0f, last + 199999u) == 3.0f && !b.watchdog_latched());
    // A corrupt frame does not count as a command.
    std::vector<uint8_t> bad = wire(MSG_HELLO, 1, 0, 0);
    bad[1] ^= 0x40;
    for (size_t i = 0; i < bad.size(); ++i) b.receive(bad[i], last + 199999u);
    CHECK(b.rx_bad() == 1);
    CHECK(b.tick(0.0f, last + 200000u) == 0.0f);
    CHECK(b.watchdog_latched() && b.mode() == MODE_OFF);
    CHECK(b.flags() == (FLAG_WATCHDOG | FLAG_STOPPED));
    std::vector<Frame> fs = s.drain();  // the board reports it with a STATUS
    CHECK(fs.size() == 1 && fs[0].type == MSG_STATUS);
    CHECK(fs[0].body[0] == (FLAG_WATCHDOG | FLAG_STOPPED));
    CHECK(get_u16(fs[0].body + 1) == 1 && get_u16(fs[0].body + 3) == 0);

    // Latched: SET_MODE/SET_VOLTAGE/SET_REFERENCE refused with status 2 ...
    t = last + 300000u;
    send_u8(b, MSG_SET_MODE, MODE_OPEN_LOOP, t);
    expect_ack(s, MSG_SET_MODE, ACK_REFUSED);
    send_f32(b, MSG_SET_VOLTAGE, 1.0f, t);
    expect_ack(s, MSG_SET_VOLTAGE, ACK_REFUSED);
    send_f32(b, MSG_SET_REFERENCE, 1.0f, t);
    expect_ack(s, MSG_SET_REFERENCE, ACK_REFUSED);
    CHECK(b.mode() == MODE_OFF && b.tick(0.0f, t + 1000) == 0.0f);
    // ... others still work ...
    send_gains(b, 1, 0, 0, 0, -12, 12, 1, t);
    expect_ack(s, MSG_SET_GAINS, ACK_OK);
    send_stream(b, 0, 1, t);
    expect_ack(s, MSG_STREAM, ACK_OK);
    // ... and it stays latched, even after long silence, until CLEAR_WATCHDOG.
    CHECK(b.tick(0.0f, t + 5000000u) == 0.0f && b.watchdog_latched());
    t += 5000000u;
    send_to(b, MSG_CLEAR_WATCHDOG, t);
    expect_ack(s, MSG_CLEAR_WATCHDOG, ACK_OK);
    CHECK(!b.watchdog_latched() && b.mode() == MODE_OFF);  // clearing does not restart
    send_u8(b, MSG_SET_MODE, MODE_OPEN_LOOP, t);
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    send_f32(b, MSG_SET_VOLTAGE, 2.0f, t);
    expect_ack(s, MSG_SET_VOLTAGE, ACK_OK);
    CHECK(b.tick(0.0f, t + 1000) == 2.0f);

    // A well-formed board->host frame from the host is not a command either.
    const uint8_t ack_body[2] = {1, 0};
    std::vector<uint8_t> foreign = wire(MSG_ACK, 0, ack_body, 2);
    for (size_t i = 0; i < foreign.size(); ++i) b.receive(foreign[i], t + 150000u);
    CHECK(b.rx_bad() == 2);
    CHECK(b.tick(0.0f, t + 200000u) == 0.0f && b.watchdog_latched());
}

static void test_board_stream_decimation() {
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    send_stream(b, 1, 0, 0);
    expect_ack(s, MSG_STREAM, ACK_BAD_VALUE);
    send_stream(b, 2, 1, 0);
    expect_ack(s, MSG_STREAM, ACK_BAD_VALUE);
    send_stream(b, 1, 10, 0);
    expect_ack(s, MSG_STREAM, ACK_OK);
    CHECK(b.streaming() && b.decimation() == 10);
    for (int k = 1; k <= 100; ++k) b.tick(0.25f * k, 1000u * k);
    std::vector<Frame> fs = s.drain();
    CHECK(fs.size() == 10);
    for (size_t i = 0; i < fs.size(); ++i) {
        CHECK(fs[i].type == MSG_SAMPLE);
        CHECK(get_u32(fs[i].body) == 10000u * (i + 1));           // ticks 10, 20, ...
        CHECK(get_f32(fs[i].body + 8) == 0.25f * 10 * (i + 1));    // y
        CHECK(get_f32(fs[i].body + 4) == 0.0f);                    // u (off)
        CHECK(get_f32(fs[i].body + 12) == 0.0f);                   // r (0 unless PID)
        CHECK(fs[i].body[16] == FLAG_STOPPED);
        if (i) CHECK(fs[i].seq == static_cast<uint16_t>(fs[i - 1].seq + 1));
    }
    send_stream(b, 1, 1, 100000);
    s.drain();
    for (int k = 1; k <= 50; ++k) b.tick(0.0f, 100000u + 1000u * k);
    CHECK(s.drain().size() == 50);
    send_stream(b, 0, 7, 200000);
    expect_ack(s, MSG_STREAM, ACK_OK);
    for (int k = 1; k <= 50; ++k) b.tick(0.0f, 200000u + 1000u * k);
    CHECK(s.drain().empty() && !b.streaming());
}

static void test_board_tx_drop() {
    // A 64-byte buffer that the UART drains by 50 bytes per ms (500 kbaud), but
    // here drained only every 5 ms: SAMPLEs that do not fit are dropped and counted,
    // never partially written, and the seq gap shows the loss to the host.
    FakeSink s(64);
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    send_stream(b, 1, 1, 0);
    s.drain();
    std::vector<Frame> got;
    for (int k = 1; k <= 100; ++k) {
        b.tick(1.0f, 1000u * k);
        if (k % 5 == 0) {
            std::vector<Frame> fs = s.drain();
            got.insert(got.end(), fs.begin(), fs.end());
        }
    }
    const size_t sample_wire = wire(MSG_SAMPLE, 0, (const uint8_t*)"\1\1\1\1\1\1\1\1\1\1\1\1\1\1\1\1\1",
                                    17).size();
    const size_t per_drain = 64 / sample_wire;  // frames that fit between drains
    CHECK(got.size() == 20 * per_drain);
    CHECK(b.tx_dropped() == 100 - got.size());
    uint32_t gaps = 0;
    for (size_t i = 1; i < got.size(); ++i) gaps += static_cast<uint16_t>(got[i].seq - got[i - 1].seq - 1);
    // SAMPLE seqs are 2..101 (INFO was 0, the STREAM ACK 1): the gaps are the drops.
    gaps += static_cast<uint32_t>(got.front().seq - 2) + static_cast<uint32_t>(101 - got.back().seq);
    CHECK(gaps == b.tx_dropped());
    // A full buffer never blocks the tick and never gets more than fits.
    FakeSink full(0);
    Board b2(full, default_config());
    b2.boot(0);
    send_stream(b2, 1, 1, 0);
    for (int k = 1; k <= 1000; ++k) b2.tick(0.0f, 1000u * k);
    CHECK(full.pending.empty());
    CHECK(b2.tx_dropped() == 1000 + 3);  // samples + INFO + ACK + the watchdog's STATUS
    printf("  tx: %u of 100 SAMPLEs dropped with a 64-byte buffer drained every 5 ms\n",
           static_cast<unsigned>(b.tx_dropped()));
}

static void test_board_pid() {
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    // PID mode before any SET_GAINS: status 1.
    send_u8(b, MSG_SET_MODE, MODE_PID, 0);
    expect_ack(s, MSG_SET_MODE, ACK_BAD_VALUE);
    // Bad gain sets are refused with status 1.
    send_gains(b, 1, 0, 0, 0, -INFINITY, 12, 1, 0);
    expect_ack(s, MSG_SET_GAINS, ACK_BAD_VALUE);
    send_gains(b, NAN, 0, 0, 0, -12, 12, 1, 0);
    expect_ack(s, MSG_SET_GAINS, ACK_BAD_VALUE);
    send_gains(b, 1, 0, 0, -1, -12, 12, 1, 0);
    expect_ack(s, MSG_SET_GAINS, ACK_BAD_VALUE);
    send_gains(b, 1, 0, 0, 0, 12, -12, 1, 0);
    expect_ack(s, MSG_SET_GAINS, ACK_BAD_VALUE);
    send_gains(b, 1, 0, 0, 0, -12, 12, 2, 0);
    expect_ack(s, MSG_SET_GAINS, ACK_BAD_VALUE);
    // The shared SET_GAINS vector, then PID mode: the board runs Pid<float> exactly.
    const PvFrame* g = pv_frame("set_gains");
    const float kp = 0.05f, ki = 1.5f, kd = 0.0005f, n = 200.0f;
    if (g) {
        for (size_t i = 0; i < g->wire_len; ++i) b.receive(g->wire[i], 0);
    } else {
        send_gains(b, kp, ki, kd, n, -12, 12, 1, 0);
    }
    expect_ack(s, MSG_SET_GAINS, ACK_OK);
    send_u8(b, MSG_SET_MODE, MODE_PID, 0);
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    send_f32(b, MSG_SET_REFERENCE, 150.25f, 0);
    expect_ack(s, MSG_SET_REFERENCE, ACK_OK);
    Pid<float> ref;
    ref.configure(kp, ki, kd, n, 1.0f / 1000.0f, true, -12.0f, true, 12.0f, true);
    float y = 0.0f;
    for (int k = 1; k <= 150; ++k) {
        const float u = b.tick(y, 1000u * k);
        CHECK(u == ref.update(150.25f - y));
        y += 0.02f * (100.0f * u - y);  // a crude first-order plant
    }
    // New gains restart the PID at rest; limits wider than the supply are cut to it.
    send_gains(b, 0.01f, 0, 0, 0, -100, 100, 0, 200000);
    expect_ack(s, MSG_SET_GAINS, ACK_OK);
    CHECK(b.mode() == MODE_PID);
    CHECK(b.tick(0.0f, 200000) == 0.01f * 150.25f && !(b.flags() & FLAG_SATURATED));
    send_gains(b, 1000, 0, 0, 0, -100, 100, 0, 201000);
    expect_ack(s, MSG_SET_GAINS, ACK_OK);
    CHECK(b.tick(0.0f, 201000) == 12.0f && (b.flags() & FLAG_SATURATED));
    send_stream(b, 1, 1, 202000);
    s.drain();
    b.tick(0.0f, 203000);
    std::vector<Frame> fs = s.drain();
    CHECK(fs.size() == 1 && get_f32(fs[0].body + 12) == 150.25f);  // r in PID mode
    CHECK(get_f32(fs[0].body + 4) == 12.0f && fs[0].body[16] == FLAG_SATURATED);
}

// ---------------------------------------------------------------- state feedback on the board

static void send_state_model(Board& b, const float* m, uint32_t now) {
    uint8_t body[40];
    for (int i = 0; i < 10; ++i) put_f32(body + 4 * i, m[i]);
    send_to(b, MSG_SET_STATE_MODEL, body, 40, now);
}
static void send_state_gains(Board& b, float k0, float k1, float ki, float lo, float hi,
                             uint8_t aw, uint32_t now) {
    uint8_t body[21];
    put_f32(body, k0); put_f32(body + 4, k1); put_f32(body + 8, ki);
    put_f32(body + 12, lo); put_f32(body + 16, hi);
    body[20] = aw;
    send_to(b, MSG_SET_STATE_GAINS, body, 21, now);
}
static void send_vector(Board& b, const char* name, uint32_t now) {
    const PvFrame* v = pv_frame(name);
    assert(v);
    for (size_t i = 0; i < v->wire_len; ++i) b.receive(v->wire[i], now);
}

static void test_board_state_feedback() {
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    // Mode 4 before the model and the gains: status 1; so is a plan in mode 4.
    send_u8(b, MSG_SET_MODE, MODE_STATE_FEEDBACK, 0);
    expect_ack(s, MSG_SET_MODE, ACK_BAD_VALUE);
    // Bad models and gains are refused with status 1.
    float bad[10] = {0.07f, -0.0087f, 1.73f, 0.97f, 0.36f, 1.2f, 0.0f, 1.0f, 0.0f, NAN};
    send_state_model(b, bad, 0);
    expect_ack(s, MSG_SET_STATE_MODEL, ACK_BAD_VALUE);
    bad[9] = 0.96f;
    bad[2] = INFINITY;
    send_state_model(b, bad, 0);
    expect_ack(s, MSG_SET_STATE_MODEL, ACK_BAD_VALUE);
    send_state_gains(b, 0.36f, 0.12f, NAN, -12, 12, 1, 0);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_BAD_VALUE);
    send_state_gains(b, 0.36f, 0.12f, 8.9f, 12, -12, 1, 0);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_BAD_VALUE);
    send_state_gains(b, 0.36f, 0.12f, 8.9f, -12, 12, 2, 0);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_BAD_VALUE);
    send_state_gains(b, 0.36f, 0.12f, 8.9f, -INFINITY, 12, 1, 0);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_BAD_VALUE);
    send_state_gains(b, 0.36f, 0.12f, 3e38f, -12, 12, 1, 0);  // huge, but ki*Ts is finite
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_OK);
    // The shared vectors: the model, the gains, mode 4; the board runs StateFeedback<float>.
    send_vector(b, "set_state_model", 0);
    expect_ack(s, MSG_SET_STATE_MODEL, ACK_OK);
    send_u8(b, MSG_SET_MODE, MODE_STATE_FEEDBACK, 0);   // both given now: accepted
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    send_vector(b, "set_state_gains", 0);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_OK);
    CHECK(b.mode() == MODE_STATE_FEEDBACK);
    send_f32(b, MSG_SET_REFERENCE, 100.0f, 0);
    expect_ack(s, MSG_SET_REFERENCE, ACK_OK);
    const PvFrame* mv = pv_frame("set_state_model");
    const PvFrame* gv = pv_frame("set_state_gains");
    float m[10], g[5];
    for (int i = 0; i < 10; ++i) m[i] = get_f32(mv->payload + 3 + 4 * i);
    for (int i = 0; i < 5; ++i) g[i] = get_f32(gv->payload + 3 + 4 * i);
    StateFeedback<float> ref;
    const float bd[2] = {m[4], m[5]}, c[2] = {m[6], m[7]}, l[2] = {m[8], m[9]};
    const float k[2] = {g[0], g[1]};
    ref.configure(2, m, bd, c, k, g[2], l, 1.0f / 1000.0f, true, g[3], true, g[4], true);
    // The motor's own ZOH model closes the loop; the board's law tracks 100 rad/s.
    float x0 = 0.0f, x1 = 0.0f;
    float u = 0.0f;
    for (int t = 1; t <= 400; ++t) {
        const float y = x1;
        u = b.tick(y, 1000u * t);
        const float ur = ref.update(100.0f, y);
        if (u != ur) fprintf(stderr, "tick %d: board %.9g, law %.9g\n", t, u, ur);
        CHECK(u == ur);
        const float n0 = m[0] * x0 + m[1] * x1 + m[4] * u, n1 = m[2] * x0 + m[3] * x1 + m[5] * u;
        x0 = n0;
        x1 = n1;
        if (t % 100 == 0) send_to(b, MSG_CLEAR_WATCHDOG, 1000u * t);  // a command: watchdog fed
        s.drain();
    }
    CHECK(fabsf(x1 - 100.0f) < 0.5f && fabsf(u) < 12.0f);
    // SAMPLE carries the reference in mode 4.
    send_stream(b, 1, 1, 401000);
    s.drain();
    b.tick(x1, 401000);
    std::vector<Frame> fs = s.drain();
    CHECK(fs.size() == 1 && get_f32(fs[0].body + 12) == 100.0f);
    send_stream(b, 0, 1, 401000);
    s.drain();
    // Limits wider than the supply are narrowed to it (the observer sees the u applied) and
    // flagged; the law's own limit is flagged.
    send_state_gains(b, 0.0f, 0.0f, 1e6f, -100, 100, 1, 402000);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_OK);
    b.tick(0.0f, 402000);
    CHECK(b.tick(0.0f, 403000) == 12.0f && (b.flags() & FLAG_SATURATED));
    send_state_gains(b, 0.0f, 0.0f, 1e6f, -2, 2, 1, 404000);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_OK);
    b.tick(0.0f, 404000);
    CHECK(b.tick(0.0f, 405000) == 2.0f && (b.flags() & FLAG_SATURATED));
    // Limits with nothing inside the supply are refused (the previous law stays).
    send_state_gains(b, 0.0f, 0.0f, 1e6f, 12, 20, 1, 405500);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_BAD_VALUE);
    send_state_gains(b, 0.0f, 0.0f, 1e6f, -30, -12, 1, 405500);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_BAD_VALUE);
    // Extreme coefficients that overflow in the law restart it at rest: never NaN.
    float huge[10] = {3e38f, 3e38f, 3e38f, 3e38f, 3e38f, 3e38f, 3e38f, 3e38f, 3e38f, 3e38f};
    send_state_model(b, huge, 406000);
    expect_ack(s, MSG_SET_STATE_MODEL, ACK_OK);
    for (int t = 0; t < 20; ++t) {
        const float out = b.tick(50.0f, 407000 + 1000u * t);
        CHECK(out == out && out >= -12.0f && out <= 12.0f);
    }
    // STOP: motor off; the watchdog ends mode 4 and refuses it while latched, though the
    // settings are still taken.
    send_vector(b, "set_state_model", 430000);
    expect_ack(s, MSG_SET_STATE_MODEL, ACK_OK);
    send_u8(b, MSG_SET_MODE, MODE_STATE_FEEDBACK, 430000);
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    send_to(b, MSG_STOP, 430000);
    expect_ack(s, MSG_STOP, ACK_OK);
    CHECK(b.mode() == MODE_OFF && b.tick(0.0f, 431000) == 0.0f);
    send_u8(b, MSG_SET_MODE, MODE_STATE_FEEDBACK, 432000);
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    for (uint32_t t = 433000; t <= 433000 + 250000; t += 1000) b.tick(0.0f, t);
    CHECK(b.watchdog_latched() && b.mode() == MODE_OFF);
    s.drain();
    send_vector(b, "set_state_gains", 700000);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_OK);
    send_u8(b, MSG_SET_MODE, MODE_STATE_FEEDBACK, 700000);
    expect_ack(s, MSG_SET_MODE, ACK_REFUSED);
    CHECK(b.tick(0.0f, 701000) == 0.0f);
    send_to(b, MSG_CLEAR_WATCHDOG, 702000);
    expect_ack(s, MSG_CLEAR_WATCHDOG, ACK_OK);
    // A plan in mode 4 runs the law from rest with the plan's reference; the settings are
    // busy while it runs.
    uint8_t plan[22] = {MODE_STATE_FEEDBACK};
    put_u32(plan + 1, 50);
    put_u16(plan + 5, 1);
    plan[7] = 1;
    send_to(b, MSG_SET_PLAN, plan, sizeof plan, 702000);
    expect_ack(s, MSG_SET_PLAN, ACK_OK);
    uint8_t level[9] = {0};
    put_u32(level + 1, 0);
    put_f32(level + 5, 80.0f);
    send_to(b, MSG_PLAN_LEVEL, level, sizeof level, 702000);
    expect_ack(s, MSG_PLAN_LEVEL, ACK_OK);
    send_to(b, MSG_RUN_PLAN, 702000);
    expect_ack(s, MSG_RUN_PLAN, ACK_OK);
    ref.reset();
    CHECK(b.tick(10.0f, 703000) == ref.update(80.0f, 10.0f));
    CHECK(b.mode() == MODE_STATE_FEEDBACK && b.reference() == 80.0f);
    s.drain();
    send_vector(b, "set_state_gains", 704000);
    expect_ack(s, MSG_SET_STATE_GAINS, ACK_BUSY);
    send_vector(b, "set_state_model", 704000);
    expect_ack(s, MSG_SET_STATE_MODEL, ACK_BUSY);
    for (int t = 1; t < 49; ++t) CHECK(b.tick(10.0f, 704000 + 1000u * t) == ref.update(80.0f, 10.0f));
    b.tick(10.0f, 760000);
    CHECK(b.plan_state() == PLAN_DONE && b.mode() == MODE_OFF);
    printf("  state feedback on the board: refusals, the shared frames, a loop to 100 rad/s, "
           "plan, watchdog\n");
}

// ---------------------------------------------------------------- relay

static void test_relay_vectors() {
    for (int k = 0; k < RELAY_CASE_COUNT; ++k) {
        const RelayCase& c = RELAY_CASES[k];
        Relay<double> rd;
        Relay<float> rf;
        rd.configure(c.amplitude, c.hysteresis, c.bias);
        rf.configure(static_cast<float>(c.amplitude), static_cast<float>(c.hysteresis),
                     static_cast<float>(c.bias));
        for (int i = 0; i < c.n; ++i) {
            const double ud = rd.update(c.errors[i]);
            const double uf = rf.update(static_cast<float>(c.errors[i]));
            if (ud != c.outputs[i] || uf != c.outputs[i]) {
                fprintf(stderr, "relay case %s tick %d: %g / %g != %g\n", c.name, i, ud, uf,
                        c.outputs[i]);
            }
            CHECK(ud == c.outputs[i]);  // f32-exact vectors: bit for bit in both
            CHECK(uf == c.outputs[i]);
        }
        rf.reset();  // after reset the side comes from the sign of the next error
        CHECK(rf.update(-1e-3f) == static_cast<float>(c.bias - c.amplitude));
        rf.reset();
        CHECK(rf.update(0.0f) == static_cast<float>(c.bias + c.amplitude));
    }
    printf("  relay: %d cases bit-for-bit in double and float\n", RELAY_CASE_COUNT);
}

static void send_relay(Board& b, float d, float eps, float bias, uint32_t now) {
    uint8_t body[12];
    put_f32(body, d); put_f32(body + 4, eps); put_f32(body + 8, bias);
    send_to(b, MSG_SET_RELAY, body, 12, now);
}

static void test_board_relay() {
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    // Bad settings are refused with status 1; relay mode needs SET_RELAY first.
    send_relay(b, 0.0f, 1.0f, 0.0f, 0);
    expect_ack(s, MSG_SET_RELAY, ACK_BAD_VALUE);
    send_relay(b, -1.0f, 1.0f, 0.0f, 0);
    expect_ack(s, MSG_SET_RELAY, ACK_BAD_VALUE);
    send_relay(b, 1.0f, -0.5f, 0.0f, 0);
    expect_ack(s, MSG_SET_RELAY, ACK_BAD_VALUE);
    send_relay(b, 1.0f, 0.5f, NAN, 0);
    expect_ack(s, MSG_SET_RELAY, ACK_BAD_VALUE);
    send_relay(b, INFINITY, 0.5f, 0.0f, 0);
    expect_ack(s, MSG_SET_RELAY, ACK_BAD_VALUE);
    send_u8(b, MSG_SET_MODE, MODE_RELAY, 0);
    expect_ack(s, MSG_SET_MODE, ACK_BAD_VALUE);
    // The shared vectors: SET_RELAY (d 2.5, eps 1.5, bias 6) then SET_MODE relay.
    const PvFrame* rv = pv_frame("set_relay");
    const PvFrame* mv = pv_frame("set_mode_relay");
    CHECK(rv != 0 && mv != 0);
    for (size_t i = 0; i < rv->wire_len; ++i) b.receive(rv->wire[i], 0);
    expect_ack(s, MSG_SET_RELAY, ACK_OK);
    send_f32(b, MSG_SET_REFERENCE, 100.0f, 0);
    expect_ack(s, MSG_SET_REFERENCE, ACK_OK);
    for (size_t i = 0; i < mv->wire_len; ++i) b.receive(mv->wire[i], 0);
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    CHECK(b.mode() == MODE_RELAY);
    // The board runs the relay on e = r - y, exactly as Relay<float>.
    Relay<float> ref;
    ref.configure(2.5f, 1.5f, 6.0f);
    const float ys[] = {90.0f, 99.0f, 100.5f, 101.4f, 101.6f, 100.0f, 98.6f, 98.4f, 99.9f,
                        101.5f, 101.51f, 50.0f};
    const float want[] = {8.5f, 8.5f, 8.5f, 8.5f, 3.5f, 3.5f, 3.5f, 8.5f, 8.5f,
                          8.5f, 3.5f, 8.5f};
    for (size_t k = 0; k < sizeof ys / sizeof ys[0]; ++k) {
        const float u = b.tick(ys[k], 1000u * (k + 1));
        CHECK(u == ref.update(100.0f - ys[k]));
        CHECK(u == want[k]);
        CHECK(!(b.flags() & FLAG_SATURATED));
    }
    // SAMPLE carries the reference in relay mode.
    send_stream(b, 1, 1, 20000);
    s.drain();
    b.tick(100.0f, 21000);
    std::vector<Frame> fs = s.drain();
    CHECK(fs.size() == 1 && get_f32(fs[0].body + 12) == 100.0f && get_f32(fs[0].body + 4) == 8.5f);
    // Outputs beyond the supply are clipped and flagged.
    send_relay(b, 10.0f, 0.0f, 6.0f, 22000);
    expect_ack(s, MSG_SET_RELAY, ACK_OK);
    CHECK(b.tick(0.0f, 23000) == 12.0f && (b.flags() & FLAG_SATURATED));
    s.drain();
    // Leaving and re-entering relay mode restarts the relay from the sign of the error.
    send_u8(b, MSG_SET_MODE, MODE_OPEN_LOOP, 24000);
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    send_u8(b, MSG_SET_MODE, MODE_RELAY, 24000);
    expect_ack(s, MSG_SET_MODE, ACK_OK);
    CHECK(b.tick(200.0f, 25000) == -4.0f);  // e < 0: starts low (6 - 10 V)
    // A latched watchdog refuses relay mode but still takes the settings.
    for (uint32_t t = 26000; t <= 26000 + 250000; t += 1000) b.tick(0.0f, t);
    CHECK(b.watchdog_latched() && b.mode() == MODE_OFF);
    s.drain();
    send_relay(b, 1.0f, 0.0f, 0.0f, 300000);
    expect_ack(s, MSG_SET_RELAY, ACK_OK);
    send_u8(b, MSG_SET_MODE, MODE_RELAY, 300000);
    expect_ack(s, MSG_SET_MODE, ACK_REFUSED);
    CHECK(b.tick(0.0f, 301000) == 0.0f);
}


// ---------------------------------------------------------------- plans (1.2)

static void send_plan(Board& b, uint8_t mode, uint32_t ticks, uint16_t dec, uint8_t levels,
                      uint16_t hold, uint32_t seed, float level, float offset, uint32_t now) {
    uint8_t body[22];
    body[0] = mode;
    put_u32(body + 1, ticks);
    put_u16(body + 5, dec);
    body[7] = levels;
    put_u16(body + 8, hold);
    put_u32(body + 10, seed);
    put_f32(body + 14, level);
    put_f32(body + 18, offset);
    send_to(b, MSG_SET_PLAN, body, sizeof body, now);
}

static void send_level(Board& b, uint8_t index, uint32_t at, float value, uint32_t now) {
    uint8_t body[9];
    body[0] = index;
    put_u32(body + 1, at);
    put_f32(body + 5, value);
    send_to(b, MSG_PLAN_LEVEL, body, sizeof body, now);
}

// Frames of one type among `fs`.
static std::vector<Frame> of_type(const std::vector<Frame>& fs, uint8_t type) {
    std::vector<Frame> out;
    for (size_t i = 0; i < fs.size(); ++i) if (fs[i].type == type) out.push_back(fs[i]);
    return out;
}

static void test_board_plan_levels() {
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    // A plan that is not complete cannot run; bad plans are refused.
    send_to(b, MSG_RUN_PLAN, 0);
    expect_ack(s, MSG_RUN_PLAN, ACK_BAD_VALUE);
    send_plan(b, MODE_PID, 10, 1, 1, 0, 0, 0, 0, 0);       // PID before SET_GAINS
    expect_ack(s, MSG_SET_PLAN, ACK_BAD_VALUE);
    send_plan(b, MODE_OPEN_LOOP, 0, 1, 1, 0, 0, 0, 0, 0);  // no ticks
    expect_ack(s, MSG_SET_PLAN, ACK_BAD_VALUE);
    send_plan(b, MODE_OPEN_LOOP, 10, 1, 17, 0, 0, 0, 0, 0);  // too many levels
    expect_ack(s, MSG_SET_PLAN, ACK_BAD_VALUE);
    send_plan(b, MODE_OPEN_LOOP, 10, 1, 0, 5, 0, 1, 0, 0);   // PRBS needs a seed
    expect_ack(s, MSG_SET_PLAN, ACK_BAD_VALUE);
    // A step: 0 V at tick 0, 6 V from tick 100, 300 ticks, every second tick sent.
    send_plan(b, MODE_OPEN_LOOP, 300, 2, 2, 0, 0, 0, 0, 0);
    expect_ack(s, MSG_SET_PLAN, ACK_OK);
    send_level(b, 1, 100, 6.0f, 0);                          // out of order
    expect_ack(s, MSG_PLAN_LEVEL, ACK_BAD_VALUE);
    send_level(b, 0, 5, 0.0f, 0);                            // the first is at tick 0
    expect_ack(s, MSG_PLAN_LEVEL, ACK_BAD_VALUE);
    send_level(b, 0, 0, 0.0f, 0);
    expect_ack(s, MSG_PLAN_LEVEL, ACK_OK);
    send_to(b, MSG_RUN_PLAN, 0);                             // one level missing
    expect_ack(s, MSG_RUN_PLAN, ACK_BAD_VALUE);
    send_level(b, 1, 300, 6.0f, 0);                          // past the end
    expect_ack(s, MSG_PLAN_LEVEL, ACK_BAD_VALUE);
    send_level(b, 1, 100, NAN, 0);
    expect_ack(s, MSG_PLAN_LEVEL, ACK_BAD_VALUE);
    send_level(b, 1, 100, 6.0f, 0);
    expect_ack(s, MSG_PLAN_LEVEL, ACK_OK);
    send_to(b, MSG_RUN_PLAN, 1000);
    expect_ack(s, MSG_RUN_PLAN, ACK_OK);
    // The host is busy and sends nothing for 0.15 s (but a PING): the plan goes on.
    uint32_t t = 5000;
    std::vector<Frame> all;
    for (int k = 0; k < 320; ++k, t += 1000) {
        if (k == 150) {
            send_f32(b, MSG_SET_VOLTAGE, 1.0f, t);  // refused: the plan owns the motor
            send_to(b, MSG_PING, (const uint8_t*)"abcd", 4, t);
        }
        const float u = b.tick(0.0f, t);
        CHECK(u == (k < 100 ? 0.0f : (k < 300 ? 6.0f : 0.0f)));
        std::vector<Frame> fs = s.drain();
        all.insert(all.end(), fs.begin(), fs.end());
    }
    std::vector<Frame> ev = of_type(all, MSG_PLAN_EVENT);
    CHECK(ev.size() == 2);
    CHECK(ev[0].body[0] == PLAN_RUNNING && get_u32(ev[0].body + 2) == 5000);
    CHECK(ev[1].body[0] == PLAN_DONE && get_u32(ev[1].body + 6) == 300);
    std::vector<Frame> sm = of_type(all, MSG_SAMPLE);
    CHECK(sm.size() == 150);  // ticks 0, 2, ..., 298; the stream stops with the plan
    for (size_t i = 0; i < sm.size(); ++i) {
        CHECK(get_u32(sm[i].body) == 5000 + 2000 * i);
        CHECK(get_f32(sm[i].body + 4) == (i < 50 ? 0.0f : 6.0f));
        CHECK(sm[i].body[16] & FLAG_PLAN);
    }
    std::vector<Frame> acks = of_type(all, MSG_ACK);
    CHECK(acks.size() == 1 && acks[0].body[0] == MSG_SET_VOLTAGE && acks[0].body[1] == ACK_BUSY);
    CHECK(b.mode() == MODE_OFF && !b.streaming() && b.plan_state() == PLAN_DONE);
    // A plan runs once.
    send_to(b, MSG_RUN_PLAN, t);
    expect_ack(s, MSG_RUN_PLAN, ACK_BAD_VALUE);
    send_to(b, MSG_PLAN_QUERY, t);
    std::vector<Frame> q = s.drain();
    CHECK(q.size() == 1 && q[0].type == MSG_PLAN_EVENT && q[0].body[0] == PLAN_DONE);
}

// ---------------------------------------------------------------- sweeps (1.4)

static void send_sweep(Board& b, uint32_t start, float increment, float ratio, float amplitude,
                       float offset, uint32_t now) {
    uint8_t body[20];
    put_u32(body, start);
    put_f32(body + 4, increment);
    put_f32(body + 8, ratio);
    put_f32(body + 12, amplitude);
    put_f32(body + 16, offset);
    send_to(b, MSG_SET_SWEEP, body, sizeof body, now);
}

static void test_board_plan_sweep() {
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    uint32_t t = 0;
    // Every target of every shared case bit for bit (labkit.rig.sweep.Sweep.targets).
    for (int c = 0; c < SWEEP_CASE_COUNT; ++c) {
        const SweepCase& k = SWEEP_CASES[c];
        send_plan(b, MODE_OPEN_LOOP, k.ticks, 1, 0, 0, 0, 0.0f, 0.0f, t);
        expect_ack(s, MSG_SET_PLAN, ACK_OK);
        send_to(b, MSG_RUN_PLAN, t);  // not ready before SET_SWEEP
        expect_ack(s, MSG_RUN_PLAN, ACK_BAD_VALUE);
        send_level(b, 0, 0, 1.0f, t);  // a sweep takes no levels
        expect_ack(s, MSG_PLAN_LEVEL, ACK_BAD_VALUE);
        send_sweep(b, k.start, k.increment, k.ratio, k.amplitude, k.offset, t);
        expect_ack(s, MSG_SET_SWEEP, ACK_OK);
        send_to(b, MSG_RUN_PLAN, t);
        expect_ack(s, MSG_RUN_PLAN, ACK_OK);
        for (uint32_t i = 0; i < k.ticks; ++i) {
            t += 1000;
            if (i % 100 == 0) {  // keep the watchdog fed
                const uint8_t token[4] = {1, 2, 3, 4};
                send_to(b, MSG_PING, token, sizeof token, t);
            }
            CHECK(b.tick(0.0f, t) == k.targets[i]);
        }
        t += 1000;
        CHECK(b.tick(0.0f, t) == 0.0f && b.mode() == MODE_OFF);
        s.drain();
    }
    // Refused: no sweep SET_PLAN before it, a start past the end, 0 Hz, Nyquist, a falling
    // sweep, a negative or infinite amplitude; a running sweep is busy.
    send_plan(b, MODE_OPEN_LOOP, 100, 1, 2, 0, 0, 0.0f, 0.0f, t);
    expect_ack(s, MSG_SET_PLAN, ACK_OK);
    send_sweep(b, 0, 1000.0f, 1.0f, 1.0f, 0.0f, t);
    expect_ack(s, MSG_SET_SWEEP, ACK_BAD_VALUE);
    send_plan(b, MODE_OPEN_LOOP, 100, 1, 0, 0, 0, 0.0f, 0.0f, t);
    expect_ack(s, MSG_SET_PLAN, ACK_OK);
    const float bad[6][4] = {{0.5f, 1.0f, 1.0f, 0.0f}, {2147483648.0f, 1.0f, 1.0f, 0.0f},
                             {1000.0f, 0.999f, 1.0f, 0.0f}, {1000.0f, 1.0f, -1.0f, 0.0f},
                             {1000.0f, 1.0f, INFINITY, 0.0f}, {NAN, 1.0f, 1.0f, 0.0f}};
    for (int i = 0; i < 6; ++i) {
        send_sweep(b, 0, bad[i][0], bad[i][1], bad[i][2], bad[i][3], t);
        expect_ack(s, MSG_SET_SWEEP, ACK_BAD_VALUE);
    }
    send_sweep(b, 100, 1000.0f, 1.0f, 1.0f, 0.0f, t);  // start past the last tick
    expect_ack(s, MSG_SET_SWEEP, ACK_BAD_VALUE);
    send_sweep(b, 99, 1000.0f, 1.0f, 1.0f, 0.0f, t);
    expect_ack(s, MSG_SET_SWEEP, ACK_OK);
    send_to(b, MSG_RUN_PLAN, t);
    expect_ack(s, MSG_RUN_PLAN, ACK_OK);
    t += 1000;
    b.tick(0.0f, t);
    s.drain();
    send_sweep(b, 0, 1000.0f, 1.0f, 1.0f, 0.0f, t);
    expect_ack(s, MSG_SET_SWEEP, ACK_BUSY);
}

static void test_board_plan_prbs_and_aborts() {
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    // Pseudo-random ±6 V about -0.5 V, 10 ticks a level: xorshift32 from the seed, top bit
    // (the first levels computed independently in Python: high, high, low, low, high).
    send_plan(b, MODE_OPEN_LOOP, 50, 1, 0, 10, 0x2545F491u, 6.0f, -0.5f, 0);
    expect_ack(s, MSG_SET_PLAN, ACK_OK);
    send_to(b, MSG_RUN_PLAN, 0);
    expect_ack(s, MSG_RUN_PLAN, ACK_OK);
    const float hi = 5.5f, lo = -6.5f;
    const float want[5] = {hi, hi, lo, lo, hi};
    for (int k = 0; k < 50; ++k) CHECK(b.tick(0.0f, 1000u * (k + 1)) == want[k / 10]);
    CHECK(b.tick(0.0f, 51000u) == 0.0f && b.mode() == MODE_OFF);
    s.drain();
    // Five levels (1.3) from -6.5 to 5.5 V: index floor(draw * 5 / 2^32) of the same draws
    // (computed independently in Python: 4, 2, 1, 0, 4); a PLAN_LEVEL is refused; two and
    // seventeen levels are refused.
    send_plan(b, MODE_OPEN_LOOP, 50, 1, 5, 10, 0x2545F491u, 6.0f, -0.5f, 52000);
    expect_ack(s, MSG_SET_PLAN, ACK_OK);
    send_level(b, 0, 0, 1.0f, 52000);
    expect_ack(s, MSG_PLAN_LEVEL, ACK_BAD_VALUE);
    send_to(b, MSG_RUN_PLAN, 52000);
    expect_ack(s, MSG_RUN_PLAN, ACK_OK);
    const float multi[5] = {5.5f, -0.5f, -3.5f, -6.5f, 5.5f};
    for (int k = 0; k < 50; ++k) CHECK(b.tick(0.0f, 53000u + 1000u * k) == multi[k / 10]);
    CHECK(b.tick(0.0f, 103000u) == 0.0f && b.mode() == MODE_OFF);
    s.drain();
    send_plan(b, MODE_OPEN_LOOP, 50, 1, 2, 10, 0x2545F491u, 6.0f, -0.5f, 104000);
    expect_ack(s, MSG_SET_PLAN, ACK_BAD_VALUE);
    send_plan(b, MODE_OPEN_LOOP, 50, 1, 17, 10, 0x2545F491u, 6.0f, -0.5f, 104000);
    expect_ack(s, MSG_SET_PLAN, ACK_BAD_VALUE);
    // The watchdog ends a plan: motor at 0, PLAN_EVENT aborted (watchdog), STATUS.
    send_plan(b, MODE_OPEN_LOOP, 100000, 1, 1, 0, 0, 0, 0, 60000);
    send_level(b, 0, 0, 6.0f, 60000);
    send_to(b, MSG_RUN_PLAN, 60000);
    s.drain();
    uint32_t t = 61000;
    for (; t < 60000 + 199000; t += 1000) CHECK(b.tick(0.0f, t) == 6.0f);
    CHECK(b.tick(0.0f, 260000) == 0.0f && b.watchdog_latched());
    std::vector<Frame> fs = s.drain();
    std::vector<Frame> ev = of_type(fs, MSG_PLAN_EVENT);  // started at 61 ms, then aborted
    CHECK(ev.size() == 2 && ev[0].body[0] == PLAN_RUNNING);
    CHECK(ev[1].body[0] == PLAN_ABORTED && ev[1].body[1] == PLAN_BY_WATCHDOG);
    CHECK(get_u32(ev[1].body + 6) == 198);  // ticks at 61 … 258 ms ran the plan
    CHECK(of_type(fs, MSG_STATUS).size() == 1 && !b.streaming());
    // STOP ends a plan at once (and so does SET_MODE); RUN_PLAN is refused while latched.
    send_to(b, MSG_CLEAR_WATCHDOG, 300000);
    send_plan(b, MODE_OPEN_LOOP, 1000, 1, 1, 0, 0, 0, 0, 300000);
    send_level(b, 0, 0, 4.0f, 300000);
    send_to(b, MSG_RUN_PLAN, 300000);
    s.drain();
    CHECK(b.tick(0.0f, 301000) == 4.0f);
    send_to(b, MSG_STOP, 301500);
    fs = s.drain();
    ev = of_type(fs, MSG_PLAN_EVENT);
    CHECK(ev.size() == 2 && ev[1].body[0] == PLAN_ABORTED && ev[1].body[1] == PLAN_BY_HOST);
    CHECK(b.tick(0.0f, 302000) == 0.0f && b.mode() == MODE_OFF);
    send_plan(b, MODE_OPEN_LOOP, 1000, 1, 1, 0, 0, 0, 0, 302000);
    send_level(b, 0, 0, 4.0f, 302000);
    s.drain();
    for (t = 303000; t <= 503000; t += 1000) b.tick(0.0f, t);  // the host goes quiet
    CHECK(b.watchdog_latched());
    s.drain();
    send_to(b, MSG_RUN_PLAN, t);
    expect_ack(s, MSG_RUN_PLAN, ACK_REFUSED);
}

// Gains whose float coefficients overflow are refused; no finite SET_GAINS, whatever the
// error, gives a non-finite or out-of-supply output (fuzzed with random bit patterns).
static float random_finite_float() {
    for (;;) {
        const uint32_t bits = (rnd() << 8) ^ rnd();
        float x;
        memcpy(&x, &bits, sizeof x);
        if (!isnan(x) && !isinf(x)) return x;
    }
}

static void test_board_gains_never_give_a_non_finite_output() {
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    send_gains(b, 1, 10, 0.01f, 1e-40f, -12, 12, 1, 0);  // 1/N overflows float
    expect_ack(s, MSG_SET_GAINS, ACK_BAD_VALUE);
    send_gains(b, 1, 10, 3e38f, 0, -12, 12, 1, 0);       // kd/Ts overflows float
    expect_ack(s, MSG_SET_GAINS, ACK_BAD_VALUE);
    send_gains(b, 1, 3e38f, 0, 0, -12, 12, 1, 0);        // ki*Ts is fine: 3e35
    expect_ack(s, MSG_SET_GAINS, ACK_OK);
    uint32_t t = 0;
    int accepted = 0;
    for (int trial = 0; trial < 3000; ++trial) {
        const float kp = random_finite_float(), ki = random_finite_float();
        const float kd = random_finite_float();
        const float n = fabsf(random_finite_float());
        float lo = random_finite_float(), hi = random_finite_float();
        if (lo > hi) { const float x = lo; lo = hi; hi = x; }
        send_gains(b, kp, ki, kd, trial % 3 == 0 ? 0.0f : n, lo, hi, trial & 1, t);
        std::vector<Frame> fs = s.drain();
        CHECK(fs.size() == 1 && fs[0].type == MSG_ACK);
        if (fs[0].body[1] != ACK_OK) continue;
        ++accepted;
        send_to(b, MSG_CLEAR_WATCHDOG, t);
        send_u8(b, MSG_SET_MODE, MODE_PID, t);
        send_f32(b, MSG_SET_REFERENCE, random_finite_float(), t);
        s.drain();
        for (int k = 0; k < 20; ++k) {
            t += 1000;
            const float y = (k % 5 == 4) ? random_finite_float() : 0.0f;
            const float u = b.tick(y, t);
            CHECK(!isnan(u) && !isinf(u) && u >= -12.0f && u <= 12.0f);
        }
    }
    CHECK(accepted > 1000);  // the fuzz reached the law, not only the refusal
}

static void test_board_state_feedback_never_gives_a_non_finite_output() {
    // 2000 random finite laws (model, observer, gains, limits) with random references and
    // measurements: every output finite and within the supply.
    FakeSink s;
    Board b(s, default_config());
    b.boot(0);
    s.drain();
    uint32_t t = 0;
    int accepted = 0;
    for (int trial = 0; trial < 2000; ++trial) {
        float m[10];
        for (int i = 0; i < 10; ++i) m[i] = (trial % 4 == 0) ? random_finite_float() * 1e-30f
                                                            : random_finite_float();
        float lo = random_finite_float(), hi = random_finite_float();
        if (lo > hi) { const float x = lo; lo = hi; hi = x; }
        send_state_model(b, m, t);
        send_state_gains(b, random_finite_float(), random_finite_float(), random_finite_float(),
                         lo, hi, trial & 1, t);
        std::vector<Frame> fs = s.drain();
        CHECK(fs.size() == 2 && fs[0].type == MSG_ACK && fs[1].type == MSG_ACK);
        if (fs[0].body[1] != ACK_OK || fs[1].body[1] != ACK_OK) continue;
        ++accepted;
        send_to(b, MSG_CLEAR_WATCHDOG, t);
        send_u8(b, MSG_SET_MODE, MODE_STATE_FEEDBACK, t);
        send_f32(b, MSG_SET_REFERENCE, random_finite_float(), t);
        s.drain();
        for (int k = 0; k < 20; ++k) {
            t += 1000;
            const float y = (k % 5 == 4) ? random_finite_float() : 0.0f;
            const float u = b.tick(y, t);
            CHECK(!isnan(u) && !isinf(u) && u >= -12.0f && u <= 12.0f);
        }
    }
    CHECK(accepted > 1000);
    printf("  state feedback: %d random laws on the board, every output finite and within "
           "the supply\n", accepted);
}

int main() {
    printf("labkit firmware core tests\n");
    test_crc();
    test_cobs_vectors();
    test_cobs_roundtrip_and_errors();
    test_protocol_vectors();
    test_frame_roundtrip();
    test_decoder_resync();
    test_pid_vectors();
    test_pid_antiwindup();
    test_state_feedback_vectors();
    test_state_feedback_clamp_and_reset();
    test_board_info_and_ping();
    test_board_open_loop_and_stop();
    test_board_watchdog();
    test_board_stream_decimation();
    test_board_tx_drop();
    test_board_pid();
    test_board_state_feedback();
    test_relay_vectors();
    test_board_relay();
    test_board_plan_levels();
    test_board_plan_prbs_and_aborts();
    test_board_plan_sweep();
    test_board_gains_never_give_a_non_finite_output();
    test_board_state_feedback_never_gives_a_non_finite_output();
    printf("ALL TESTS PASSED: 24 groups, %d checks (%d protocol vectors, %d PID cases, "
           "%d state-feedback cases, %d relay cases, %d sweeps)\n", g_checks, PV_FRAME_COUNT,
           PID_CASE_COUNT, STATE_FEEDBACK_CASE_COUNT, RELAY_CASE_COUNT, SWEEP_CASE_COUNT);
    return 0;
}
