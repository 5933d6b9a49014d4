// The board's relay law (protocol 1.1, mode 3): the hysteresis relay of
// Astrom and Hagglund's relay-feedback test, one decision per control tick.
// The same law as labkit.rig.virtual.RelayLaw (shared vectors in
// firmware/test/vectors/relay.json):
//
//   e = r - y
//   first tick after reset(): high = (e >= 0)
//   afterwards:  high and e < -eps  -> low
//                low  and e >  eps  -> high      (otherwise keep the last output)
//   u = bias + d  when high,  bias - d  when low
//
// d (amplitude) and bias are in volts, eps (hysteresis) in the measurement's
// unit. Templated on the scalar like Pid: float on the board, double in tests.
#ifndef LABKIT_RELAY_H
#define LABKIT_RELAY_H

namespace labkit {

template <typename T>
class Relay {
public:
    Relay() : amplitude_(0), hysteresis_(0), bias_(0), high_(true), started_(false) {}

    void configure(T amplitude, T hysteresis, T bias) {
        amplitude_ = amplitude;
        hysteresis_ = hysteresis;
        bias_ = bias;
        reset();
    }

    // The next update() chooses its side from the sign of the error afresh.
    void reset() {
        high_ = true;
        started_ = false;
    }

    // One tick with error e = r - y; returns the relay output (V).
    T update(T e) {
        if (!started_) {
            high_ = (e >= T(0));
            started_ = true;
        } else if (high_ && e < -hysteresis_) {
            high_ = false;
        } else if (!high_ && e > hysteresis_) {
            high_ = true;
        }
        return high_ ? bias_ + amplitude_ : bias_ - amplitude_;
    }

    bool high() const { return high_; }
    T amplitude() const { return amplitude_; }
    T hysteresis() const { return hysteresis_; }
    T bias() const { return bias_; }

private:
    T amplitude_, hysteresis_, bias_;
    bool high_, started_;
};

}  // namespace labkit

#endif
