use super::*;
use proptest::prelude::*;

const CYCLE_S: f64 = 0.01;

/// The linearised pendulum under the reference alone, in small Euler–Cromer steps
/// (what the observer's model must agree with when nothing corrects it).
#[derive(Debug, Default)]
struct Pendulum {
    theta: f64,
    rate: f64,
}

impl Pendulum {
    fn step(&mut self, accel: f64, dt: f64, rope_m: f64) {
        let n = 100;
        let h = dt / f64::from(n);
        for _ in 0..n {
            self.rate += (-G_MPS2 / rope_m * self.theta - accel / rope_m) * h;
            self.theta += self.rate * h;
        }
    }
    fn amplitude_rad(&self, rope_m: f64) -> f64 {
        self.theta.hypot(self.rate / (G_MPS2 / rope_m).sqrt())
    }
}

/// A fixed-seed LCG: uniform in [−1, 1).
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// The crane the observer watches: the nonlinear pendulum (1 ms steps) under a
/// trolley that follows the reference `delay_s` late at `ratio`, a sensor that
/// samples every `period_s`, publishes `latency_s` later with ±`noise_m`, and a
/// 10 ms control cycle that feeds the observer.
struct Rig {
    rope_m: f64,
    theta: f64,
    rate: f64,
    delay_s: f64,
    ratio: f64,
    period_s: f64,
    latency_s: f64,
    noise_m: f64,
    rng: Lcg,
    /// Samples taken, waiting to be published: (publish at, value).
    queue: Vec<(f64, f64)>,
    published: (f64, u16),
    frozen: bool,
    t: f64,
    obs: SwayObserver,
}

impl Rig {
    fn new(rope_m: f64, theta0: f64, seed: u64) -> Self {
        let sensor = SensorParams {
            latency_s: 0.06,
            timeout_s: 0.2,
        };
        Self {
            rope_m,
            theta: theta0,
            rate: 0.0,
            delay_s: 0.2,
            ratio: 0.985,
            period_s: 0.05,
            latency_s: 0.06,
            noise_m: 0.001,
            rng: Lcg(seed),
            queue: Vec::new(),
            published: (f64::NAN, 0),
            frozen: false,
            t: 0.0,
            obs: SwayObserver::new(Some(sensor), rope_m),
        }
    }

    /// Run until `until_s` with the reference `reference(t)`.
    fn run(&mut self, until_s: f64, reference: impl Fn(f64) -> f64) {
        let sub = 10;
        while self.t < until_s - 1e-9 {
            for _ in 0..sub {
                let h = CYCLE_S / sub as f64;
                let v = |t: f64| self.ratio * reference(t - self.delay_s);
                let a = (v(self.t + h) - v(self.t)) / h;
                let l = self.rope_m;
                let acc = -(a * self.theta.cos() + G_MPS2 * self.theta.sin()) / l;
                self.rate += acc * h;
                self.theta += self.rate * h;
                self.t += h;
                let k = (self.t / self.period_s).round();
                if (self.t - k * self.period_s).abs() < 0.5 * h {
                    let noise = self.noise_m * self.rng.uniform();
                    let value = l * self.theta.sin() + noise;
                    self.queue.push((self.t + self.latency_s, value));
                }
                while let Some(&(at, value)) = self.queue.first() {
                    if at > self.t + 1e-12 {
                        break;
                    }
                    self.queue.remove(0);
                    if !self.frozen {
                        self.published = (value, self.published.1.wrapping_add(1));
                    }
                }
            }
            let now = self.t;
            self.obs.step(
                now,
                reference(now),
                self.rope_m,
                self.delay_s + 0.5 * CYCLE_S,
                self.ratio,
            );
            self.obs.sensor(now, self.published.0, self.published.1);
        }
    }

    fn error_rad(&self) -> f64 {
        let w = self.obs.omega_radps();
        let s = self.obs.swing();
        (s.theta_rad - self.theta).hypot((s.rate_radps - self.rate) / w)
    }
}

fn deg(x: f64) -> f64 {
    x.to_radians()
}

fn trapezoid(t: f64) -> f64 {
    // 0.25 m/s² for 4 s, cruise 1 m/s, from 3.5 s on.
    (0.25 * (t - 3.5)).clamp(0.0, 1.0)
}

fn fast_ramp(t: f64) -> f64 {
    // 0.5 m/s² for 2 s from 1 s on: not one period at rope 4 m, it leaves a swing.
    (0.5 * (t - 1.0)).clamp(0.0, 1.0)
}

#[test]
fn converges_from_a_wrong_initial_state() {
    let mut rig = Rig::new(4.0, deg(2.0), 3);
    rig.run(0.5, |_| 0.0);
    assert_eq!(rig.obs.source(), SwaySource::Lost, "not trusted yet");
    assert!(
        rig.error_rad() > deg(0.5),
        "starts wrong: {}",
        rig.error_rad()
    );
    rig.run(2.5, |_| 0.0);
    assert_eq!(rig.obs.source(), SwaySource::Fused);
    assert!(
        rig.error_rad() < deg(0.05),
        "{}",
        rig.error_rad().to_degrees()
    );
}

#[test]
fn without_a_sensor_the_model_alone_runs() {
    let mut obs = SwayObserver::new(None, 4.0);
    let mut model = Pendulum::default();
    let mut last_v = 0.0;
    for i in 0..=600 {
        let t = i as f64 * CYCLE_S;
        let v = fast_ramp(t);
        obs.step(t, v, 4.0, 0.0, 1.0);
        obs.sensor(t, 0.3, i as u16);
        if i > 0 {
            model.step((v - last_v) / CYCLE_S, CYCLE_S, 4.0);
        }
        last_v = v;
    }
    assert_eq!(obs.source(), SwaySource::Model);
    // The same pendulum under the same reference (no delay, ratio 1).
    assert!(model.amplitude_rad(4.0) > deg(0.5));
    let s = obs.swing();
    let lagged = s.theta_rad.hypot(s.rate_radps / obs.omega_radps());
    assert!(
        (lagged - model.amplitude_rad(4.0)).abs() < deg(0.05),
        "{lagged} {model:?}"
    );
}

#[test]
fn a_frozen_counter_is_lost_within_the_timeout_and_the_model_goes_on() {
    let mut rig = Rig::new(4.0, deg(1.5), 5);
    rig.run(3.0, |_| 0.0);
    assert_eq!(rig.obs.source(), SwaySource::Fused);
    rig.frozen = true;
    rig.run(3.0 + 0.2 + 0.02, trapezoid);
    assert_eq!(rig.obs.source(), SwaySource::Lost);
    // The model goes on through a whole move without the sensor: the error stays
    // what the drive model's mismatch (none here) and the last correction left.
    rig.run(9.0, trapezoid);
    assert_eq!(rig.obs.source(), SwaySource::Lost);
    assert!(
        rig.error_rad() < deg(0.1),
        "{}",
        rig.error_rad().to_degrees()
    );
    // Back: trusted again after the acquisition.
    rig.frozen = false;
    rig.run(9.5, trapezoid);
    assert_eq!(rig.obs.source(), SwaySource::Lost);
    rig.run(11.0, trapezoid);
    assert_eq!(rig.obs.source(), SwaySource::Fused);
}

#[test]
fn nan_is_lost_at_once() {
    let mut obs = SwayObserver::new(
        Some(SensorParams {
            latency_s: 0.06,
            timeout_s: 0.2,
        }),
        4.0,
    );
    for i in 0..200 {
        let t = i as f64 * CYCLE_S;
        obs.step(t, 0.0, 4.0, 0.2, 1.0);
        obs.sensor(t, 0.0, (i / 5) as u16);
    }
    assert_eq!(obs.source(), SwaySource::Fused);
    obs.step(2.0, 0.0, 4.0, 0.2, 1.0);
    obs.sensor(2.0, f64::NAN, 1000);
    assert_eq!(obs.source(), SwaySource::Lost);
    // Implausible (beyond 20°) is the same.
    let mut obs2 = obs.clone();
    obs2.sensor(2.01, 4.0 * 0.5, 1001);
    assert_eq!(obs2.source(), SwaySource::Lost);
    assert_eq!(obs2.swing(), obs.swing(), "nothing taken from it");
}

#[test]
fn a_jump_is_rejected_and_repeated_jumps_lose_the_sensor() {
    let mut obs = SwayObserver::new(
        Some(SensorParams {
            latency_s: 0.06,
            timeout_s: 0.2,
        }),
        4.0,
    );
    let mut t = 0.0;
    let mut seq = 0u16;
    let mut feed = |obs: &mut SwayObserver, value: f64, t: &mut f64| {
        for _ in 0..5 {
            *t += CYCLE_S;
            obs.step(*t, 0.0, 4.0, 0.2, 1.0);
        }
        seq = seq.wrapping_add(1);
        obs.sensor(*t, value, seq);
    };
    for _ in 0..40 {
        feed(&mut obs, 0.0, &mut t);
    }
    assert_eq!(obs.source(), SwaySource::Fused);
    let before = obs.swing();
    feed(&mut obs, 0.2, &mut t);
    assert_eq!(obs.source(), SwaySource::Fused);
    assert_eq!(obs.swing(), before, "a single jump is not taken");
    feed(&mut obs, 0.0, &mut t);
    feed(&mut obs, 0.2, &mut t);
    feed(&mut obs, 0.2, &mut t);
    assert_eq!(obs.source(), SwaySource::Fused);
    feed(&mut obs, 0.2, &mut t);
    assert_eq!(obs.source(), SwaySource::Lost, "three in a row");
}

#[test]
fn bad_inputs_change_nothing() {
    let mut obs = SwayObserver::new(None, 4.0);
    obs.step(1.0, 0.0, 4.0, 0.2, 1.0);
    let before = obs.swing();
    obs.step(f64::NAN, 1.0, 4.0, 0.2, 1.0);
    obs.step(0.5, 1.0, 4.0, 0.2, 1.0);
    assert_eq!(obs.swing(), before);
    assert_eq!(obs.now_s(), Some(1.0));
    obs.step(1.01, f64::NAN, -1.0, f64::NAN, -3.0);
    assert!(obs.swing().theta_rad.is_finite());
    assert_eq!(obs.rope_m(), 4.0);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5a22_0bad),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// With 60 ms latency, ±1 mm of noise, 50 ms samples and a move under way, the
    /// fused estimate stays within 0.1° of the truth once acquired, any rope, any
    /// initial swing.
    #[test]
    fn error_stays_bounded_with_latency_and_noise(
        rope_m in 1.0f64..10.0,
        theta0_deg in -3.0f64..3.0,
        seed in 1u64..1000,
    ) {
        let mut rig = Rig::new(rope_m, deg(theta0_deg), seed);
        rig.run(2.0, |_| 0.0);
        let mut worst: f64 = 0.0;
        for j in 0..80 {
            rig.run(2.0 + 0.1 * f64::from(j), trapezoid);
            worst = worst.max(rig.error_rad());
        }
        prop_assert_eq!(rig.obs.source(), SwaySource::Fused);
        prop_assert!(worst < deg(0.1), "worst {}°", worst.to_degrees());
    }
}
