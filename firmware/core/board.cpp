#include "board.h"

#include <math.h>
#include <string.h>

namespace labkit {

namespace {

bool finite(float x) { return !isnan(x) && !isinf(x); }
float clip(float x, float lo, float hi) { return x < lo ? lo : (x > hi ? hi : x); }
void saturating_inc(uint16_t& n) { if (n != 0xFFFF) ++n; }

}  // namespace

BoardConfig default_config() {
    BoardConfig c;
    c.tick_hz = 1000;
    c.sensor = 0;
    c.name = "labkit-rig";
    c.u_min = -12.0f;
    c.u_max = 12.0f;
    c.watchdog_us = 200000UL;
    return c;
}

Board::Board(TxSink& tx, const BoardConfig& config)
    : tx_(tx), config_(config), mode_(MODE_OFF), latched_(false), saturated_(false),
      streaming_(false), decimation_(1), decim_count_(0), voltage_(0.0f), reference_(0.0f),
      gains_set_(false), relay_set_(false), u_(0.0f), last_cmd_us_(0), tx_seq_(0),
      tx_dropped_(0), rx_foreign_(0), ticks_(0) {
}

void Board::boot(uint32_t now_us) {
    last_cmd_us_ = now_us;
    send_info();
}

uint8_t Board::flags() const {
    uint8_t f = 0;
    if (latched_) f |= FLAG_WATCHDOG;
    if (mode_ == MODE_OFF) f |= FLAG_STOPPED;
    if (saturated_) f |= FLAG_SATURATED;
    return f;
}

uint16_t Board::rx_bad() const {
    const uint32_t n = static_cast<uint32_t>(decoder_.rejected()) + rx_foreign_;
    return n > 0xFFFF ? 0xFFFF : static_cast<uint16_t>(n);
}

void Board::receive(uint8_t byte, uint32_t now_us) {
    Frame f;
    if (decoder_.feed(byte, f)) {
        if (is_host_message(f.type)) {
            last_cmd_us_ = now_us;
            handle(f, now_us);
        } else {
            saturating_inc(rx_foreign_);
        }
    }
}

void Board::enter_off() {
    mode_ = MODE_OFF;
    voltage_ = 0.0f;
    u_ = 0.0f;
    saturated_ = false;
}

void Board::handle(const Frame& f, uint32_t now_us) {
    (void)now_us;
    const uint8_t* b = f.body;
    switch (f.type) {
        case MSG_HELLO:
            send_info();
            break;
        case MSG_SET_MODE:
            if (latched_) { send_ack(f.type, ACK_REFUSED); break; }
            handle_set_mode(b[0]);
            break;
        case MSG_SET_VOLTAGE: {
            if (latched_) { send_ack(f.type, ACK_REFUSED); break; }
            const float v = get_f32(b);
            if (!finite(v)) { send_ack(f.type, ACK_BAD_VALUE); break; }
            voltage_ = v;
            send_ack(f.type, ACK_OK);
            break;
        }
        case MSG_SET_REFERENCE: {
            if (latched_) { send_ack(f.type, ACK_REFUSED); break; }
            const float r = get_f32(b);
            if (!finite(r)) { send_ack(f.type, ACK_BAD_VALUE); break; }
            reference_ = r;
            send_ack(f.type, ACK_OK);
            break;
        }
        case MSG_SET_GAINS: {
            const float kp = get_f32(b), ki = get_f32(b + 4), kd = get_f32(b + 8);
            const float n = get_f32(b + 12), lo = get_f32(b + 16), hi = get_f32(b + 20);
            const uint8_t aw = b[24];
            // As labkit.controllers.PID accepts them: finite values, N >= 0 (0 = no
            // filter), u_min < u_max, anti_windup 0 or 1.
            const bool ok = finite(kp) && finite(ki) && finite(kd) && finite(n) && n >= 0.0f &&
                            finite(lo) && finite(hi) && lo < hi && aw <= 1;
            if (!ok) { send_ack(f.type, ACK_BAD_VALUE); break; }
            pid_.configure(kp, ki, kd, n, 1.0f / static_cast<float>(config_.tick_hz),
                           true, lo, true, hi, aw == 1);
            pid_.reset();  // new gains start the controller at rest
            gains_set_ = true;
            send_ack(f.type, ACK_OK);
            break;
        }
        case MSG_SET_RELAY:
            handle_set_relay(b);
            break;
        case MSG_STREAM: {
            const uint8_t on = b[0];
            const uint16_t dec = get_u16(b + 1);
            if (on > 1 || (on == 1 && dec == 0)) { send_ack(f.type, ACK_BAD_VALUE); break; }
            streaming_ = (on == 1);
            if (streaming_) decimation_ = dec;
            decim_count_ = 0;
            send_ack(f.type, ACK_OK);
            break;
        }
        case MSG_PING: {
            uint8_t body[4];
            memcpy(body, b, 4);
            send(MSG_PONG, body, 4);
            break;
        }
        case MSG_CLEAR_WATCHDOG:
            latched_ = false;
            send_ack(f.type, ACK_OK);
            break;
        case MSG_STOP:
            enter_off();
            send_ack(f.type, ACK_OK);
            break;
        default:
            break;
    }
}

void Board::handle_set_mode(uint8_t m) {
    // PID mode needs gains first, relay mode its settings.
    if (m > MODE_RELAY || (m == MODE_PID && !gains_set_) || (m == MODE_RELAY && !relay_set_)) {
        send_ack(MSG_SET_MODE, ACK_BAD_VALUE);
        return;
    }
    if (m == MODE_OFF) {
        enter_off();
    } else {
        if (m == MODE_PID && mode_ != MODE_PID) pid_.reset();  // start at rest
        if (m == MODE_RELAY && mode_ != MODE_RELAY) relay_.reset();  // side from the error
        mode_ = static_cast<Mode>(m);
    }
    send_ack(MSG_SET_MODE, ACK_OK);
}

void Board::handle_set_relay(const uint8_t* b) {
    const float d = get_f32(b), eps = get_f32(b + 4), bias = get_f32(b + 8);
    // As labkit.tuning.relay_test accepts them: d > 0, eps >= 0, all finite. Like
    // SET_GAINS this only configures, so a latched watchdog does not refuse it.
    if (!(finite(d) && d > 0.0f && finite(eps) && eps >= 0.0f && finite(bias))) {
        send_ack(MSG_SET_RELAY, ACK_BAD_VALUE);
        return;
    }
    relay_.configure(d, eps, bias);  // restarts the relay: its side from the next error
    relay_set_ = true;
    send_ack(MSG_SET_RELAY, ACK_OK);
}

void Board::trip_watchdog() {
    enter_off();
    latched_ = true;
    send_status();
}

float Board::tick(float y, uint32_t now_us) {
    ++ticks_;
    // Watchdog: no valid host frame for watchdog_us -> motor 0, mode off, latched.
    const int32_t since = static_cast<int32_t>(now_us - last_cmd_us_);
    if (!latched_ && since >= static_cast<int32_t>(config_.watchdog_us)) {
        trip_watchdog();
    }
    bool sat = false;
    float u = 0.0f;
    float r = 0.0f;
    if (mode_ == MODE_OPEN_LOOP) {
        u = voltage_;
    } else if (mode_ == MODE_PID) {
        r = reference_;
        u = pid_.update(r - y, &sat);
    } else if (mode_ == MODE_RELAY) {
        r = reference_;
        u = relay_.update(r - y);
    }
    // Whatever the mode, the bridge cannot give more than its supply.
    const float u_supply = clip(u, config_.u_min, config_.u_max);
    if (u_supply != u) sat = true;
    u = u_supply;
    u_ = u;
    saturated_ = sat;
    if (streaming_ && ++decim_count_ >= decimation_) {
        decim_count_ = 0;
        uint8_t body[17];
        put_u32(body, now_us);
        put_f32(body + 4, u);
        put_f32(body + 8, y);
        put_f32(body + 12, r);
        body[16] = flags();
        send(MSG_SAMPLE, body, sizeof body);
    }
    return u;
}

bool Board::send(uint8_t type, const uint8_t* body, size_t len) {
    uint8_t wire[MAX_WIRE];
    const size_t n = encode_frame(type, tx_seq_, body, len, wire, sizeof wire);
    // seq counts every frame the board produces, so a dropped one shows as a gap.
    ++tx_seq_;
    if (n == 0 || tx_.available() < n) {
        saturating_inc(tx_dropped_);
        return false;
    }
    tx_.write(wire, n);
    return true;
}

void Board::send_info() {
    uint8_t body[5 + INFO_NAME_LEN];
    body[0] = PROTOCOL_MAJOR;
    body[1] = PROTOCOL_MINOR;
    put_u16(body + 2, config_.tick_hz);
    body[4] = config_.sensor;
    memset(body + 5, 0, INFO_NAME_LEN);
    const char* name = config_.name ? config_.name : "";
    for (size_t i = 0; i < INFO_NAME_LEN && name[i]; ++i) {
        body[5 + i] = static_cast<uint8_t>(name[i]);
    }
    send(MSG_INFO, body, sizeof body);
}

void Board::send_ack(uint8_t type, uint8_t status) {
    const uint8_t body[2] = {type, status};
    send(MSG_ACK, body, 2);
}

void Board::send_status() {
    uint8_t body[5];
    body[0] = flags();
    put_u16(body + 1, rx_bad());
    put_u16(body + 3, tx_dropped_);
    send(MSG_STATUS, body, sizeof body);
}

}  // namespace labkit
