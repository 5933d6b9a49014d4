// The board's state machine: modes, control tick, command handling, watchdog
// and a transmit path that never blocks. No Arduino headers: the sketch feeds
// it received bytes and timer ticks, and gives it a TxSink.
#ifndef LABKIT_BOARD_H
#define LABKIT_BOARD_H

#include <stddef.h>
#include <stdint.h>

#include "pid.h"
#include "protocol.h"
#include "relay.h"
#include "state_feedback.h"

namespace labkit {

// Where the board writes its frames (Serial on the board, a buffer in tests).
class TxSink {
public:
    // Bytes that can be written now without blocking (Serial.availableForWrite()).
    virtual size_t available() = 0;
    // Writes n <= available() bytes.
    virtual void write(const uint8_t* data, size_t n) = 0;

protected:
    ~TxSink() {}
};

enum Mode { MODE_OFF = 0, MODE_OPEN_LOOP = 1, MODE_PID = 2, MODE_RELAY = 3,
            MODE_STATE_FEEDBACK = 4 };  // 4: since 1.5

const int SF_STATES = 2;  // the state-feedback law's states on the wire: current, speed

struct BoardConfig {
    uint16_t tick_hz;            // control tick rate (1000 default)
    uint8_t sensor;              // 0 tachometer, 1 encoder
    const char* name;            // at most 16 ASCII characters
    float u_min, u_max;          // supply limits (V): every output is clipped to them
    uint32_t watchdog_us;        // 200000
};

BoardConfig default_config();

class Board {
public:
    Board(TxSink& tx, const BoardConfig& config);

    // At boot: announces itself (INFO). `now_us` starts the watchdog clock.
    void boot(uint32_t now_us);
    // Feeds one received byte; acts on a complete valid host frame.
    void receive(uint8_t byte, uint32_t now_us);
    // One control tick: measurement y, board clock now_us. Returns the output
    // voltage to apply (0 when off or after the watchdog fired).
    float tick(float y, uint32_t now_us);

    Mode mode() const { return mode_; }
    bool watchdog_latched() const { return latched_; }
    bool streaming() const { return streaming_; }
    uint16_t decimation() const { return decimation_; }
    float output() const { return u_; }
    float reference() const { return reference_; }
    uint8_t flags() const;
    uint16_t rx_bad() const;
    uint16_t tx_dropped() const { return tx_dropped_; }
    uint16_t tx_seq() const { return tx_seq_; }
    uint32_t ticks() const { return ticks_; }
    uint8_t plan_state() const { return plan_state_; }
    uint32_t plan_tick() const { return plan_tick_; }

private:
    void handle(const Frame& f, uint32_t now_us);
    void handle_set_mode(uint8_t mode);
    void handle_set_relay(const uint8_t* body);
    void handle_set_state_model(const uint8_t* body);
    void handle_set_state_gains(const uint8_t* body);
    bool configure_state_feedback(const float* model, const float* gains, uint8_t aw);
    bool state_feedback_set() const { return sf_model_set_ && sf_gains_set_; }
    void handle_set_plan(const uint8_t* body);
    void handle_plan_level(const uint8_t* body);
    void handle_set_sweep(const uint8_t* body);
    void handle_run_plan();
    bool plan_busy() const { return plan_state_ == PLAN_RUNNING || plan_pending_; }
    void start_plan(uint32_t now_us);
    void plan_target();
    void end_plan(uint8_t state, uint8_t reason);
    void send_plan_event();
    void enter_off();
    bool send(uint8_t type, const uint8_t* body, size_t len);
    void send_info();
    void send_ack(uint8_t type, uint8_t status);
    void send_status();
    void trip_watchdog();
    void count_rx_bad();

    TxSink& tx_;
    BoardConfig config_;
    FrameDecoder decoder_;
    Pid<float> pid_;
    Relay<float> relay_;
    // State feedback (1.5): SET_STATE_MODEL (Ad, Bd, C, L) and SET_STATE_GAINS (K, ki,
    // limits, anti-windup) as received; mode 4 needs both.
    StateFeedback<float> sf_;
    float sf_model_[10];         // ad00 ad01 ad10 ad11 bd0 bd1 c0 c1 l0 l1
    float sf_gains_[5];          // k0 k1 ki u_min u_max
    uint8_t sf_aw_;              // 0 none, 1 clamp
    bool sf_model_set_, sf_gains_set_;
    Mode mode_;
    bool latched_;
    bool saturated_;
    bool streaming_;
    uint16_t decimation_;
    uint16_t decim_count_;
    float voltage_;       // open-loop setpoint
    float reference_;     // PID reference
    bool gains_set_;      // SET_MODE PID is refused (status 1) until SET_GAINS
    bool relay_set_;      // SET_MODE relay is refused (status 1) until SET_RELAY
    float u_;             // last applied output
    uint32_t last_cmd_us_;
    uint16_t tx_seq_;
    uint16_t tx_dropped_;
    uint16_t rx_foreign_;  // well-formed frames that are not host commands
    uint32_t ticks_;

    // The plan (protocol 1.2): what the board applies at its own ticks while the host
    // only records. Configured by SET_PLAN and PLAN_LEVEL, started by RUN_PLAN.
    struct Level { uint32_t at; float value; };
    uint8_t plan_mode_;          // MODE_OPEN_LOOP (target: voltage), MODE_PID or MODE_RELAY
                                 // (target: reference)
    uint32_t plan_ticks_;        // length in ticks
    uint16_t plan_decimation_;   // a SAMPLE every this many plan ticks, from tick 0
    uint8_t plan_levels_;        // levels expected
    uint8_t plan_levels_set_;    // levels received (in order)
    uint16_t prbs_hold_;         // ticks per random level (0: the levels give the target)
    uint32_t prbs_seed_;
    float prbs_level_, prbs_offset_;
    Level levels_[MAX_PLAN_LEVELS];
    bool plan_ready_;            // configured completely
    bool plan_pending_;          // RUN_PLAN received: starts at the next tick
    uint8_t plan_state_;         // PLAN_IDLE, _RUNNING, _DONE, _ABORTED
    uint8_t plan_reason_;
    uint32_t plan_tick_;         // ticks run of the current (or last) plan
    uint32_t plan_start_us_;     // board time of its tick 0
    uint8_t plan_next_;          // next level to apply
    uint32_t prbs_state_;        // xorshift32
    // The sine sweep (1.4): SET_PLAN with levels 0 and prbs_hold 0, then SET_SWEEP.
    bool plan_sweep_;            // the plan's target is a sweep
    uint32_t sweep_start_;       // plan tick of the sine's start (offset before it)
    float sweep_increment_;      // phase step at the start (2^-32 turns per tick)
    float sweep_ratio_;          // growth of the step per tick (>= 1)
    float sweep_amplitude_, sweep_offset_;
    uint32_t sweep_phase_;       // running phase (a turn is 2^32)
    float sweep_step_;           // running phase step
};

}  // namespace labkit

#endif
