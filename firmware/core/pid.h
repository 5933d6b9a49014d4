// The sampled PID law of labkit.controllers (module notes and SampledLaw),
// with the same order of floating-point operations:
//
//   d   = a*D + c*(e - e_prev)
//   v   = kp*e + I + d
//   u   = clip(v, u_min, u_max)
//   stp = ki*Ts*e            ((ki*Ts)*e, left to right as in Python)
//   clamp: stp = 0 if u != v and sign(stp) == sign(v - u)
//   I  += stp;  D = d;  e_prev = e
//
// with a = Tf/(Tf + Ts), c = kd/(Tf + Ts), Tf = 1/N (PID.discretization), or
// a = 0, c = kd/Ts for N = 0 (no filter). Templated on the scalar: float on the
// board, double to check bit-for-bit against Python's float64.
// Build without floating-point contraction (-ffp-contract=off) so that no
// fused multiply-add changes the rounding.
#ifndef LABKIT_PID_H
#define LABKIT_PID_H

namespace labkit {

template <typename T>
class Pid {
public:
    Pid() : kp_(0), ki_(0), Ts_(1), a_(0), c_(0), u_min_(0), u_max_(0), clamp_(true),
            limited_lo_(false), limited_hi_(false) { reset(); }

    // N = 0: no derivative filter. has_min/has_max false: no limit on that side.
    void configure(T kp, T ki, T kd, T N, T Ts, bool has_min, T u_min, bool has_max, T u_max,
                   bool clamp) {
        kp_ = kp;
        ki_ = ki;
        Ts_ = Ts;
        if (N == T(0)) {
            a_ = T(0);
            c_ = kd / Ts;
        } else {
            const T tf = T(1) / N;
            a_ = tf / (tf + Ts);
            c_ = kd / (tf + Ts);
        }
        limited_lo_ = has_min;
        limited_hi_ = has_max;
        u_min_ = u_min;
        u_max_ = u_max;
        clamp_ = clamp;
    }

    void reset() {
        integral_ = T(0);
        derivative_ = T(0);
        last_error_ = T(0);
    }

    // One tick; returns the limited output u_k. *saturated = (u != v).
    T update(T e, bool* saturated = 0) {
        const T d = a_ * derivative_ + c_ * (e - last_error_);
        const T v = kp_ * e + integral_ + d;
        T u = v;
        if (limited_lo_ && u < u_min_) u = u_min_;   // np.clip: min(max(v, lo), hi)
        if (limited_hi_ && u > u_max_) u = u_max_;
        T step = ki_ * Ts_ * e;
        if (clamp_ && u != v && sign(step) == sign(v - u)) step = T(0);
        integral_ = integral_ + step;
        derivative_ = d;
        last_error_ = e;
        if (saturated) *saturated = (u != v);
        return u;
    }

    // Whether every coefficient the law multiplies by is finite in T: kp, a, c and ki*Ts.
    // Finite gains can still overflow here in float (N = 1e-40 makes 1/N infinite,
    // kd = 3e38 makes kd/Ts infinite); the board refuses such gains.
    bool coefficients_finite() const {
        return finite(kp_) && finite(a_) && finite(c_) && finite(ki_ * Ts_);
    }

    // Whether the state is finite: an integral or filtered derivative that overflowed
    // would hold the output at a limit for ever; the board then restarts the law at rest.
    bool state_finite() const {
        return finite(integral_) && finite(derivative_) && finite(last_error_);
    }

    T a() const { return a_; }
    T c() const { return c_; }
    T integral() const { return integral_; }

private:
    static bool finite(T x) { return x == x && x - x == T(0); }  // not NaN, not ±inf
    static int sign(T x) { return (x > T(0)) - (x < T(0)); }

    T kp_, ki_, Ts_, a_, c_, u_min_, u_max_;
    bool clamp_, limited_lo_, limited_hi_;
    T integral_, derivative_, last_error_;
};

}  // namespace labkit

#endif
