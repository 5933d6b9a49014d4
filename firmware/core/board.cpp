#include "board.h"

#include <math.h>
#include <string.h>

namespace labkit {

namespace {

bool finite(float x) { return !isnan(x) && !isinf(x); }
// The supply clip. NaN maps to 0 V: no arithmetic the board does may reach the bridge
// as NaN (on an AVR, converting NaN to the PWM's int is undefined behaviour).
float clip(float x, float lo, float hi) {
    if (isnan(x)) return 0.0f;
    return x < lo ? lo : (x > hi ? hi : x);
}

// xorshift32 (Marsaglia): the plan's pseudo-random levels, bit for bit as
// labkit.rig.plan.prbs_levels computes them on the host.
uint32_t xorshift32(uint32_t& s) {
    s ^= s << 13;
    s ^= s >> 17;
    s ^= s << 5;
    return s;
}
void saturating_inc(uint16_t& n) { if (n != 0xFFFF) ++n; }

// sin(2 pi phase / 2^32) with additions and multiplications only (protocol 1.4), bit for bit
// as labkit.rig.sweep.sine_of_phase: fold the half turn onto the quarter wave, keep the top
// 24 bits (exact in float), an odd polynomial for sin(pi/2 t) on -1..1 (error 7.2e-7).
float sine_of_phase(uint32_t phase) {
    int32_t x = static_cast<int32_t>(phase);
    if (x > 0x40000000L) x = static_cast<int32_t>(0x80000000UL - static_cast<uint32_t>(x));
    else if (x < -0x40000000L) x = static_cast<int32_t>(-static_cast<int64_t>(0x80000000UL) - x);
    const float t = static_cast<float>(x >> 7) * (1.0f / 8388608.0f);  // 2^-23, exact
    const float t2 = t * t;
    return t * (1.570791f + t2 * (-0.6458926f + t2 * (0.07943392f + t2 * -0.00433284f)));
}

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
      tx_dropped_(0), rx_foreign_(0), ticks_(0), plan_mode_(MODE_OFF), plan_ticks_(0),
      plan_decimation_(1), plan_levels_(0), plan_levels_set_(0), prbs_hold_(0), prbs_seed_(0),
      prbs_level_(0.0f), prbs_offset_(0.0f), plan_ready_(false), plan_pending_(false),
      plan_state_(PLAN_IDLE), plan_reason_(0), plan_tick_(0), plan_start_us_(0),
      plan_next_(0), prbs_state_(0), plan_sweep_(false), sweep_start_(0),
      sweep_increment_(0.0f), sweep_ratio_(1.0f), sweep_amplitude_(0.0f), sweep_offset_(0.0f),
      sweep_phase_(0), sweep_step_(0.0f) {
    for (int i = 0; i < 10; ++i) sf_model_[i] = 0.0f;
    for (int i = 0; i < 5; ++i) sf_gains_[i] = 0.0f;
    sf_gains_[3] = -1.0f;
    sf_gains_[4] = 1.0f;
    sf_aw_ = 1;
    sf_model_set_ = sf_gains_set_ = false;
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
    if (plan_state_ == PLAN_RUNNING) f |= FLAG_PLAN;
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
    // While a plan runs the board follows the plan alone: what would change it is refused
    // (busy); STOP and SET_MODE end it (below).
    if (plan_busy() && (f.type == MSG_SET_VOLTAGE || f.type == MSG_SET_REFERENCE ||
                        f.type == MSG_SET_GAINS || f.type == MSG_SET_RELAY ||
                        f.type == MSG_STREAM || f.type == MSG_SET_PLAN ||
                        f.type == MSG_PLAN_LEVEL || f.type == MSG_RUN_PLAN ||
                        f.type == MSG_SET_SWEEP || f.type == MSG_SET_STATE_MODEL ||
                        f.type == MSG_SET_STATE_GAINS)) {
        send_ack(f.type, ACK_BUSY);
        return;
    }
    switch (f.type) {
        case MSG_HELLO:
            send_info();
            break;
        case MSG_SET_MODE:
            if (plan_busy()) end_plan(PLAN_ABORTED, PLAN_BY_HOST);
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
            // And, which Python's float64 does not need: every coefficient the law uses
            // finite in float (kd = 3e38 or N = 1e-40 overflow here); refused gains
            // leave the previous ones in place.
            const bool ok = finite(kp) && finite(ki) && finite(kd) && finite(n) && n >= 0.0f &&
                            finite(lo) && finite(hi) && lo < hi && aw <= 1;
            if (!ok) { send_ack(f.type, ACK_BAD_VALUE); break; }
            Pid<float> candidate;
            candidate.configure(kp, ki, kd, n, 1.0f / static_cast<float>(config_.tick_hz),
                                true, lo, true, hi, aw == 1);
            if (!candidate.coefficients_finite()) { send_ack(f.type, ACK_BAD_VALUE); break; }
            pid_ = candidate;
            pid_.reset();  // new gains start the controller at rest
            gains_set_ = true;
            send_ack(f.type, ACK_OK);
            break;
        }
        case MSG_SET_RELAY:
            handle_set_relay(b);
            break;
        case MSG_SET_STATE_MODEL:
            handle_set_state_model(b);
            break;
        case MSG_SET_STATE_GAINS:
            handle_set_state_gains(b);
            break;
        case MSG_SET_PLAN:
            handle_set_plan(b);
            break;
        case MSG_PLAN_LEVEL:
            handle_plan_level(b);
            break;
        case MSG_SET_SWEEP:
            handle_set_sweep(b);
            break;
        case MSG_RUN_PLAN:
            handle_run_plan();
            break;
        case MSG_PLAN_QUERY:
            send_plan_event();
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
            if (plan_busy()) end_plan(PLAN_ABORTED, PLAN_BY_HOST);
            enter_off();
            send_ack(f.type, ACK_OK);
            break;
        default:
            break;
    }
}

void Board::handle_set_mode(uint8_t m) {
    // PID mode needs gains first, relay mode its settings, state feedback its model and
    // its gains.
    if (m > MODE_STATE_FEEDBACK || (m == MODE_PID && !gains_set_) ||
        (m == MODE_RELAY && !relay_set_) ||
        (m == MODE_STATE_FEEDBACK && !state_feedback_set())) {
        send_ack(MSG_SET_MODE, ACK_BAD_VALUE);
        return;
    }
    if (m == MODE_OFF) {
        enter_off();
    } else {
        if (m == MODE_PID && mode_ != MODE_PID) pid_.reset();  // start at rest
        if (m == MODE_RELAY && mode_ != MODE_RELAY) relay_.reset();  // side from the error
        if (m == MODE_STATE_FEEDBACK && mode_ != MODE_STATE_FEEDBACK) sf_.reset();  // at rest
        mode_ = static_cast<Mode>(m);
    }
    send_ack(MSG_SET_MODE, ACK_OK);
}

// Configures sf_ from a model and gains if every coefficient is finite in float (ki*Ts
// included); false leaves sf_ as it was. The law starts at rest.
bool Board::configure_state_feedback(const float* m, const float* g, uint8_t aw) {
    StateFeedback<float> candidate;
    const float bd[SF_STATES] = {m[4], m[5]}, c[SF_STATES] = {m[6], m[7]};
    const float l[SF_STATES] = {m[8], m[9]}, k[SF_STATES] = {g[0], g[1]};
    // The law's limits, inside the supply: then the u the observer is fed is the u the
    // bridge gives (the supply clip in tick() never changes it).
    const float lo = g[3] > config_.u_min ? g[3] : config_.u_min;
    const float hi = g[4] < config_.u_max ? g[4] : config_.u_max;
    candidate.configure(SF_STATES, m, bd, c, k, g[2], l,
                        1.0f / static_cast<float>(config_.tick_hz), true, lo, true, hi,
                        aw == 1);
    if (!candidate.coefficients_finite()) return false;
    sf_ = candidate;
    return true;
}

void Board::handle_set_state_model(const uint8_t* b) {
    // Ad, Bd, C, L: finite. Like SET_GAINS this only configures (a latched watchdog does
    // not refuse it); a refused model leaves the previous one in place.
    float m[10];
    bool ok = true;
    for (int i = 0; i < 10; ++i) {
        m[i] = get_f32(b + 4 * i);
        ok = ok && finite(m[i]);
    }
    if (!ok || !configure_state_feedback(m, sf_gains_, sf_aw_)) {
        send_ack(MSG_SET_STATE_MODEL, ACK_BAD_VALUE);
        return;
    }
    for (int i = 0; i < 10; ++i) sf_model_[i] = m[i];
    sf_model_set_ = true;
    send_ack(MSG_SET_STATE_MODEL, ACK_OK);
}

void Board::handle_set_state_gains(const uint8_t* b) {
    // As labkit.controllers.StateFeedbackLaw accepts them: finite gains, u_min < u_max
    // (also once narrowed to the supply), anti_windup 0 or 1; and ki*Ts finite in float.
    float g[5];
    bool ok = true;
    for (int i = 0; i < 5; ++i) {
        g[i] = get_f32(b + 4 * i);
        ok = ok && finite(g[i]);
    }
    const uint8_t aw = b[20];
    ok = ok && g[3] < g[4] && aw <= 1 && g[3] < config_.u_max && g[4] > config_.u_min;
    if (!ok || !configure_state_feedback(sf_model_, g, aw)) {
        send_ack(MSG_SET_STATE_GAINS, ACK_BAD_VALUE);
        return;
    }
    for (int i = 0; i < 5; ++i) sf_gains_[i] = g[i];
    sf_aw_ = aw;
    sf_gains_set_ = true;
    send_ack(MSG_SET_STATE_GAINS, ACK_OK);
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

void Board::handle_set_plan(const uint8_t* b) {
    const uint8_t mode = b[0];
    const uint32_t ticks = get_u32(b + 1);
    const uint16_t dec = get_u16(b + 5);
    const uint8_t levels = b[7];
    const uint16_t hold = get_u16(b + 8);
    const uint32_t seed = get_u32(b + 10);
    const float level = get_f32(b + 14), offset = get_f32(b + 18);
    // A plan drives one target from tick 0: either up to 16 levels (the first at tick 0)
    // or pseudo-random levels held for `hold` ticks (seed != 0): offset ± level (levels 0),
    // or since 1.3 one of `levels` (3 … 16) evenly spaced from offset - level to + level,
    // or since 1.4 (levels 0, hold 0) a sine sweep that SET_SWEEP describes.
    const bool random_ok = (levels == 0 || (levels >= 3 && levels <= MAX_PLAN_LEVELS));
    const bool target_ok = hold == 0 ? (levels <= MAX_PLAN_LEVELS)
        : (random_ok && seed != 0 && finite(level) && finite(offset) &&
           finite(offset + level) && finite(offset - level));
    const bool ok = mode >= MODE_OPEN_LOOP && mode <= MODE_STATE_FEEDBACK && ticks >= 1 &&
                    dec >= 1 && target_ok && (mode != MODE_PID || gains_set_) &&
                    (mode != MODE_RELAY || relay_set_) &&
                    (mode != MODE_STATE_FEEDBACK || state_feedback_set());
    plan_ready_ = false;
    if (!ok) { send_ack(MSG_SET_PLAN, ACK_BAD_VALUE); return; }
    plan_mode_ = mode;
    plan_ticks_ = ticks;
    plan_decimation_ = dec;
    plan_levels_ = levels;
    plan_levels_set_ = 0;
    prbs_hold_ = hold;
    prbs_seed_ = seed;
    prbs_level_ = level;
    prbs_offset_ = offset;
    plan_sweep_ = (levels == 0 && hold == 0);
    plan_ready_ = hold > 0;  // levels wait for PLAN_LEVEL, a sweep for SET_SWEEP
    send_ack(MSG_SET_PLAN, ACK_OK);
}

void Board::handle_set_sweep(const uint8_t* b) {
    const uint32_t start = get_u32(b);
    const float increment = get_f32(b + 4), ratio = get_f32(b + 8);
    const float amplitude = get_f32(b + 12), offset = get_f32(b + 16);
    // After a sweep SET_PLAN; the first frequency above 0 and below Nyquist (2^31), a
    // rising sweep, the targets finite (as labkit.rig.sweep.Sweep accepts them).
    const bool ok = plan_sweep_ && start < plan_ticks_ && finite(increment) &&
                    increment >= 1.0f && increment < 2147483648.0f && finite(ratio) &&
                    ratio >= 1.0f && finite(amplitude) && amplitude >= 0.0f &&
                    finite(offset) && finite(fabsf(offset) + amplitude);
    if (!ok) { plan_ready_ = false; send_ack(MSG_SET_SWEEP, ACK_BAD_VALUE); return; }
    sweep_start_ = start;
    sweep_increment_ = increment;
    sweep_ratio_ = ratio;
    sweep_amplitude_ = amplitude;
    sweep_offset_ = offset;
    plan_ready_ = true;
    send_ack(MSG_SET_SWEEP, ACK_OK);
}

void Board::handle_plan_level(const uint8_t* b) {
    const uint8_t index = b[0];
    const uint32_t at = get_u32(b + 1);
    const float value = get_f32(b + 5);
    // In order, the first at tick 0, times not decreasing and inside the plan.
    const bool ok = prbs_hold_ == 0 && index == plan_levels_set_ && index < plan_levels_ &&
                    finite(value) &&
                    at < plan_ticks_ && (index == 0 ? at == 0 : at >= levels_[index - 1].at);
    if (!ok) { send_ack(MSG_PLAN_LEVEL, ACK_BAD_VALUE); return; }
    levels_[index].at = at;
    levels_[index].value = value;
    ++plan_levels_set_;
    plan_ready_ = (plan_levels_set_ == plan_levels_);
    send_ack(MSG_PLAN_LEVEL, ACK_OK);
}

void Board::handle_run_plan() {
    if (latched_) { send_ack(MSG_RUN_PLAN, ACK_REFUSED); return; }
    if (!plan_ready_) { send_ack(MSG_RUN_PLAN, ACK_BAD_VALUE); return; }
    plan_pending_ = true;  // starts at the next tick, on the board's clock
    send_ack(MSG_RUN_PLAN, ACK_OK);
}

void Board::start_plan(uint32_t now_us) {
    plan_pending_ = false;
    plan_ready_ = false;  // a plan runs once; the host sends it again to repeat it
    plan_state_ = PLAN_RUNNING;
    plan_reason_ = 0;
    plan_tick_ = 0;
    plan_start_us_ = now_us;
    plan_next_ = 0;
    prbs_state_ = prbs_seed_;
    sweep_phase_ = 0;
    sweep_step_ = sweep_increment_;
    if (plan_mode_ == MODE_PID && mode_ != MODE_PID) pid_.reset();
    if (plan_mode_ == MODE_RELAY && mode_ != MODE_RELAY) relay_.reset();
    if (plan_mode_ == MODE_STATE_FEEDBACK && mode_ != MODE_STATE_FEEDBACK) sf_.reset();
    mode_ = static_cast<Mode>(plan_mode_);
    streaming_ = true;
    decimation_ = plan_decimation_;
    decim_count_ = static_cast<uint16_t>(plan_decimation_ - 1);  // tick 0 is sent
    send_plan_event();
}

void Board::plan_target() {
    float target;
    if (plan_sweep_) {  // 1.4: offset until the start, then offset + amplitude sin(phase)
        if (plan_tick_ < sweep_start_) {
            target = sweep_offset_;
        } else {
            target = sweep_offset_ + sweep_amplitude_ * sine_of_phase(sweep_phase_);
            sweep_phase_ += static_cast<uint32_t>(sweep_step_);
            const float next = sweep_step_ * sweep_ratio_;
            if (next < 2147483648.0f) sweep_step_ = next;  // never past Nyquist
        }
    } else if (prbs_hold_ > 0) {
        if (plan_tick_ % prbs_hold_ != 0) return;
        const uint32_t draw = xorshift32(prbs_state_);
        if (plan_levels_ == 0) {  // binary: the top bit
            target = (draw >> 31) != 0 ? prbs_offset_ + prbs_level_ : prbs_offset_ - prbs_level_;
        } else {  // multi-level (1.3): index floor(draw * levels / 2^32), float32 steps
            const uint8_t index = static_cast<uint8_t>(
                (static_cast<uint64_t>(draw) * plan_levels_) >> 32);
            const float step = (2.0f * prbs_level_) / static_cast<float>(plan_levels_ - 1);
            target = (prbs_offset_ - prbs_level_) + static_cast<float>(index) * step;
        }
    } else {
        if (plan_next_ >= plan_levels_ || levels_[plan_next_].at > plan_tick_) return;
        while (plan_next_ < plan_levels_ && levels_[plan_next_].at <= plan_tick_) ++plan_next_;
        target = levels_[plan_next_ - 1].value;
    }
    if (plan_mode_ == MODE_OPEN_LOOP) voltage_ = target;
    else reference_ = target;
}

void Board::end_plan(uint8_t state, uint8_t reason) {
    plan_pending_ = false;
    if (plan_state_ != PLAN_RUNNING) return;
    plan_state_ = state;
    plan_reason_ = reason;
    enter_off();
    streaming_ = false;
    send_plan_event();
}

void Board::send_plan_event() {
    uint8_t body[10];
    body[0] = plan_state_;
    body[1] = plan_reason_;
    put_u32(body + 2, plan_start_us_);
    put_u32(body + 6, plan_tick_);
    send(MSG_PLAN_EVENT, body, sizeof body);
}

void Board::trip_watchdog() {
    enter_off();
    latched_ = true;
    end_plan(PLAN_ABORTED, PLAN_BY_WATCHDOG);
    send_status();
}

float Board::tick(float y, uint32_t now_us) {
    ++ticks_;
    // Watchdog: no valid host frame for watchdog_us -> motor 0, mode off, latched.
    const int32_t since = static_cast<int32_t>(now_us - last_cmd_us_);
    if (!latched_ && since >= static_cast<int32_t>(config_.watchdog_us)) {
        trip_watchdog();
    }
    if (plan_pending_) start_plan(now_us);
    const bool in_plan = plan_state_ == PLAN_RUNNING;
    if (in_plan) plan_target();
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
    } else if (mode_ == MODE_STATE_FEEDBACK) {
        r = reference_;
        u = sf_.update(r, y, &sat);
    }
    // A law that overflowed (inf - inf in extreme gains) restarts at rest; the tick
    // applies 0 V.
    if (mode_ == MODE_PID && !(finite(u) && pid_.state_finite())) pid_.reset();
    if (mode_ == MODE_STATE_FEEDBACK && !(finite(u) && sf_.state_finite())) sf_.reset();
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
    if (in_plan && ++plan_tick_ >= plan_ticks_) end_plan(PLAN_DONE, 0);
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
