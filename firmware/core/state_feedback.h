// The board's state-feedback law (protocol 1.5, mode 4): u = -K x^ + I on a discrete
// Luenberger observer of the zero-order-hold model, with an integrator I = ki*z held in
// volts and clamped like the PID's. The same law as labkit.controllers.StateFeedbackLaw
// (module notes of labkit/controllers/_state_feedback.py), with the same order of
// floating-point operations, every sum left to right:
//
//   e    = r - y
//   kx   = K[0]*x[0] + K[1]*x[1] + ... + K[n-1]*x[n-1]
//   v    = I - kx
//   u    = v; u = u_min if u < u_min; u = u_max if u > u_max   (a missing limit is skipped)
//   stp  = (ki*Ts)*e
//   clamp: stp = 0 if u != v and sign(stp) == sign(v - u)
//   I   += stp
//   cx   = C[0]*x[0] + ... + C[n-1]*x[n-1]
//   nu   = y - cx
//   x'[i] = Ad[i][0]*x[0] + ... + Ad[i][n-1]*x[n-1] + Bd[i]*u + L[i]*nu    (each i)
//   x    = x'
//
// n = 1 ... 3 states (the board's protocol carries n = 2: current and speed). Templated on
// the scalar like Pid: float on the board, double to check bit for bit against Python's
// float64 on the shared vectors (test/vectors/state_feedback.json). Build without
// floating-point contraction (-ffp-contract=off) so that no fused multiply-add changes the
// rounding; the loops are written out so the compiler keeps the order.
#ifndef LABKIT_STATE_FEEDBACK_H
#define LABKIT_STATE_FEEDBACK_H

namespace labkit {

template <typename T>
class StateFeedback {
public:
    static const int MAX_STATES = 3;

    StateFeedback() : n_(1), ki_(0), Ts_(1), step_gain_(0), u_min_(0), u_max_(0), clamp_(true),
                      limited_lo_(false), limited_hi_(false) {
        for (int i = 0; i < MAX_STATES; ++i) {
            for (int j = 0; j < MAX_STATES; ++j) ad_[i][j] = T(0);
            bd_[i] = c_[i] = k_[i] = l_[i] = T(0);
        }
        reset();
    }

    // ad: n*n row-major; bd, c, k, l: n each. has_min/has_max false: no limit on that side.
    // n outside 1 ... MAX_STATES is taken as MAX_STATES' nearest bound.
    void configure(int n, const T* ad, const T* bd, const T* c, const T* k, T ki, const T* l,
                   T Ts, bool has_min, T u_min, bool has_max, T u_max, bool clamp) {
        n_ = n < 1 ? 1 : (n > MAX_STATES ? MAX_STATES : n);
        for (int i = 0; i < n_; ++i) {
            for (int j = 0; j < n_; ++j) ad_[i][j] = ad[i * n_ + j];
            bd_[i] = bd[i];
            c_[i] = c[i];
            k_[i] = k[i];
            l_[i] = l[i];
        }
        ki_ = ki;
        Ts_ = Ts;
        step_gain_ = ki * Ts;
        limited_lo_ = has_min;
        limited_hi_ = has_max;
        u_min_ = u_min;
        u_max_ = u_max;
        clamp_ = clamp;
        reset();
    }

    // Back to rest: integrator 0, estimate 0.
    void reset() {
        for (int i = 0; i < MAX_STATES; ++i) x_[i] = T(0);
        integral_ = T(0);
    }

    // Starting estimate x^[0] (n values).
    void set_estimate(const T* x) {
        for (int i = 0; i < n_; ++i) x_[i] = x[i];
    }

    // One tick; returns the limited output u_k. *saturated = (u != v).
    T update(T r, T y, bool* saturated = 0) {
        const T e = r - y;
        T kx = k_[0] * x_[0];
        for (int j = 1; j < n_; ++j) kx = kx + k_[j] * x_[j];
        const T v = integral_ - kx;
        T u = v;
        if (limited_lo_ && u < u_min_) u = u_min_;
        if (limited_hi_ && u > u_max_) u = u_max_;
        T step = step_gain_ * e;
        if (clamp_ && u != v && sign(step) == sign(v - u)) step = T(0);
        integral_ = integral_ + step;
        T cx = c_[0] * x_[0];
        for (int j = 1; j < n_; ++j) cx = cx + c_[j] * x_[j];
        const T nu = y - cx;
        T next[MAX_STATES];
        for (int i = 0; i < n_; ++i) {
            T acc = ad_[i][0] * x_[0];
            for (int j = 1; j < n_; ++j) acc = acc + ad_[i][j] * x_[j];
            acc = acc + bd_[i] * u;
            acc = acc + l_[i] * nu;
            next[i] = acc;
        }
        for (int i = 0; i < n_; ++i) x_[i] = next[i];
        if (saturated) *saturated = (u != v);
        return u;
    }

    // Whether every coefficient the law multiplies by is finite in T: Ad, Bd, C, K, L and
    // ki*Ts (finite doubles can overflow in float; the board refuses such coefficients).
    bool coefficients_finite() const {
        if (!finite(step_gain_) || !finite(ki_)) return false;
        for (int i = 0; i < n_; ++i) {
            for (int j = 0; j < n_; ++j) if (!finite(ad_[i][j])) return false;
            if (!finite(bd_[i]) || !finite(c_[i]) || !finite(k_[i]) || !finite(l_[i])) return false;
        }
        return true;
    }

    // Whether the state is finite: an estimate or integral that overflowed would hold the
    // output at a limit for ever; the board then restarts the law at rest.
    bool state_finite() const {
        if (!finite(integral_)) return false;
        for (int i = 0; i < n_; ++i) if (!finite(x_[i])) return false;
        return true;
    }

    int n() const { return n_; }
    T integral() const { return integral_; }
    T estimate(int i) const { return x_[i]; }

private:
    static bool finite(T x) { return x == x && x - x == T(0); }  // not NaN, not ±inf
    static int sign(T x) { return (x > T(0)) - (x < T(0)); }

    int n_;
    T ad_[MAX_STATES][MAX_STATES], bd_[MAX_STATES], c_[MAX_STATES], k_[MAX_STATES],
        l_[MAX_STATES];
    T ki_, Ts_, step_gain_, u_min_, u_max_;
    bool clamp_, limited_lo_, limited_hi_;
    T x_[MAX_STATES], integral_;
};

}  // namespace labkit

#endif
