use super::*;

/// An initial contact of bout 1 at a 0.55-s step period.
fn contact(t_s: f64, side: Side) -> GaitEvent {
    GaitEvent {
        t_s,
        boundary_s: t_s,
        kind: EventKind::InitialContact,
        side,
        bout: 1,
        index: 0,
        step_period_s: 0.55,
        decided_at_s: t_s,
        side_confidence: 1.0,
    }
}

/// Vertical acceleration of a 4-cm pelvis bounce at a 0.55-s step period.
fn bounce(t: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI / 0.55;
    -0.02 * w * w * (w * t).cos()
}

/// The bouts (and the counters) of nine contacts 0.55 s apart over pelvis samples `at` gives.
fn walk_bouts(at: impl Fn(f64) -> PelvisSample) -> (Vec<Bout>, EstimatorCounters) {
    let times: Vec<f64> = (0..9).map(|k| 1.0 + 0.55 * k as f64).collect();
    bouts_of(&times, |t| Some(at(t)))
}

/// The bouts of alternating contacts at `times` over the samples `at` gives (None: lost).
fn bouts_of(
    times: &[f64],
    at: impl Fn(f64) -> Option<PelvisSample>,
) -> (Vec<Bout>, EstimatorCounters) {
    let mut core = ParameterEstimator::new(EstimatorParams::default());
    for i in 0..=1000 {
        if let Some(s) = at(i as f64 / 100.0) {
            core.push_sample(s);
        }
    }
    let mut out = Vec::new();
    for (k, &t) in times.iter().enumerate() {
        let side = if k % 2 == 0 { Side::Left } else { Side::Right };
        out.extend(core.push_event(contact(t, side)));
    }
    out.extend(core.finish());
    let bouts = out
        .into_iter()
        .filter_map(|o| match o {
            Output::Bout(b) => Some(b),
            _ => None,
        })
        .collect();
    (bouts, core.counters)
}

/// The bouts among an estimator's outputs.
fn bouts_in(out: &[Output]) -> Vec<&Bout> {
    out.iter()
        .filter_map(|o| match o {
            Output::Bout(b) => Some(b),
            _ => None,
        })
        .collect()
}

/// A pelvis sample of the 4-cm bounce (times `scale`), the sensor's vertical tilted by
/// `tilt_deg` about its x axis.
fn pelvis(t: f64, scale: f64, tilt_deg: f64) -> PelvisSample {
    let a = tilt_deg.to_radians();
    PelvisSample {
        t_s: t,
        vertical_acc_mps2: scale * bounce(t),
        yaw_rate_radps: 0.0,
        angles_deg: [0.0; 3],
        up_in_sensor: [0.0, a.sin(), a.cos()],
    }
}

#[test]
fn a_sensor_that_keeps_tilting_is_not_walking() {
    // Worn: the trunk sways ±5° (0.3 Hz) — one bout.
    let sway = |t: f64| 5.0 * (2.0 * std::f64::consts::PI * 0.3 * t).sin();
    let (bouts, counters) = walk_bouts(|t| pelvis(t, 1.0, sway(t)));
    assert_eq!((bouts.len(), counters.unsteady_posture_bouts), (1, 0));
    // Turned in the hand at 40 °/s (44° from one 1.1-s stride to the next): left out, counted.
    let turned = |t: f64| pelvis(t, 1.0, 40.0 * t);
    let (bouts, counters) = walk_bouts(turned);
    assert!(bouts.is_empty(), "{bouts:?}");
    assert_eq!(counters.unsteady_posture_bouts, 1);
    let samples = (0..=300).map(|i| turned(i as f64 / 100.0)).collect();
    let change = posture_change_deg(&samples, &[stride_at(0.0), stride_at(1.1)]);
    assert!((change - 44.0).abs() < 0.5, "{change}");
}

/// A stride of 1.1 s from `t_s` (only its times matter here).
fn stride_at(t_s: f64) -> Stride {
    Stride {
        index: 0,
        bout: 1,
        side: Side::Left,
        start_s: t_s,
        end_s: t_s + 1.1,
        length_m: f64::NAN,
        duration_s: 1.1,
        speed_mps: f64::NAN,
        stance_s: None,
        swing_s: None,
        double_support_s: None,
    }
}

#[test]
fn bout_speed_is_the_distance_over_the_time_of_the_same_strides() {
    // Steps of 0.55 s but one of 0.8 s whose samples were lost (0.2 s gap): its two strides
    // (1.35 s) have no length, so their time is not walking time of the strides measured.
    let mut times: Vec<f64> = (0..5).map(|k| 1.0 + 0.55 * k as f64).collect();
    times.extend((0..6).map(|k| 1.0 + 0.55 * 4.0 + 0.8 + 0.55 * k as f64));
    let lost = |t: f64| t > 3.4 && t < 3.6;
    let (bouts, _) = bouts_of(&times, |t| (!lost(t)).then(|| pelvis(t, 1.0, 0.0)));
    let [bout] = bouts.as_slice() else {
        panic!("{bouts:?}")
    };
    assert!(bout.stride_length_m.count >= 4, "{bout:?}");
    let speed = bout.stride_length_m.mean / 1.1;
    assert!((bout.walking_speed_mps - speed).abs() < 1e-9, "{bout:?}");
}

#[test]
fn hours_without_walking_keep_memory_bounded() {
    // A walk, then two hours of sitting: the bout is closed 30 s after its last event and
    // reported as without the sitting; the samples kept stay at a minute.
    let times: Vec<f64> = (0..9).map(|k| 1.0 + 0.55 * k as f64).collect();
    let (expected, _) = bouts_of(&times, |t| Some(pelvis(t, 1.0, 0.0)));
    let mut core = ParameterEstimator::new(EstimatorParams::default());
    let mut out = Vec::new();
    let mut events = times.iter().enumerate().peekable();
    let mut most = 0;
    for i in 0..(2 * 3600 * 100) {
        let t = i as f64 / 100.0;
        core.push_sample(pelvis(t, if t < 7.0 { 1.0 } else { 0.0 }, 0.0));
        // Each contact is given 2 s after it, as the detector does.
        while let Some((k, &tc)) = events.next_if(|(_, tc)| **tc + 2.0 <= t) {
            let side = if k % 2 == 0 { Side::Left } else { Side::Right };
            out.extend(core.push_event(contact(tc, side)));
        }
        most = most.max(core.samples.len());
    }
    assert!(most <= 60 * 100 + 1, "{most} samples kept");
    out.extend(core.finish());
    let bouts: Vec<Bout> = out
        .into_iter()
        .filter_map(|o| match o {
            Output::Bout(b) => Some(b),
            _ => None,
        })
        .collect();
    // (Debug text: the bouts hold NaN, which is not equal to itself.)
    assert_eq!(bouts.len(), 1);
    assert!(
        format!("{bouts:?}") == format!("{expected:?}"),
        "{:?}",
        bouts[0].n_steps
    );
    // An event of the closed bout (a live link's extreme lag): dropped and counted.
    assert!(core.push_event(contact(100.0, Side::Left)).is_empty());
    assert_eq!(core.counters.late_events, 1);
}

#[test]
fn a_pelvis_rising_more_than_a_walking_step_can_is_not_walking() {
    // 4 cm a step: one bout; 20 cm (over 0.15 of the 1-m leg): left out, counted.
    let (bouts, counters) = walk_bouts(|t| pelvis(t, 1.0, 0.0));
    assert_eq!((bouts.len(), counters.implausible_excursion_bouts), (1, 0));
    let (bouts, counters) = walk_bouts(|t| pelvis(t, 5.0, 0.0));
    assert!(bouts.is_empty(), "{bouts:?}");
    assert_eq!(counters.implausible_excursion_bouts, 1);
}

#[test]
fn a_sample_without_a_yaw_rate_is_skipped_not_a_nan_step() {
    let mut core = ParameterEstimator::new(EstimatorParams::default());
    for i in 0..=110 {
        let t = i as f64 / 100.0;
        core.push_sample(PelvisSample {
            t_s: t,
            vertical_acc_mps2: bounce(t),
            yaw_rate_radps: if i == 30 { f64::NAN } else { 0.0 },
            angles_deg: [0.0; 3],
            up_in_sensor: [0.0, 0.0, 1.0],
        });
    }
    assert!(core.push_event(contact(0.0, Side::Left)).is_empty());
    let out = core.push_event(contact(0.55, Side::Left));
    let [Output::Step(step)] = out.as_slice() else {
        panic!("{out:?}")
    };
    assert_eq!(step.heading_change_deg, 0.0);
    assert!(step.length_m.is_finite() && step.length_m > 0.3, "{step:?}");
}

#[test]
fn a_step_with_lost_samples_has_no_length() {
    // 0.2 s lost at the start, in the middle or at the end of the step; 0.05 s is not enough.
    for (lost, has_length) in [
        (0..20, false),
        (20..40, false),
        (36..56, false),
        (20..25, true),
    ] {
        let mut core = ParameterEstimator::new(EstimatorParams::default());
        for i in (0..=110).filter(|i| !lost.contains(i)) {
            let t = i as f64 / 100.0;
            core.push_sample(PelvisSample {
                t_s: t,
                vertical_acc_mps2: bounce(t),
                yaw_rate_radps: 0.0,
                angles_deg: [0.0; 3],
                up_in_sensor: [0.0, 0.0, 1.0],
            });
        }
        assert!(core.push_event(contact(0.0, Side::Left)).is_empty());
        let out = core.push_event(contact(0.55, Side::Left));
        let [Output::Step(step)] = out.as_slice() else {
            panic!("{out:?}")
        };
        assert_eq!(step.length_m.is_finite(), has_length, "{lost:?}: {step:?}");
    }
}

#[test]
fn a_slow_step_counts_in_the_cadence_but_has_no_length() {
    // Steps of 1.8 s (a severely impaired walker's: 33 steps/min) are steps of the bout; the
    // pendulum's length is not trusted past 1.5 s. Steps of 1.2 s keep their length.
    for (period, has_length) in [(1.8, false), (1.2, true)] {
        let mut core = ParameterEstimator::new(EstimatorParams::default());
        for i in 0..=1200 {
            let t = i as f64 / 100.0;
            core.push_sample(pelvis(t, 1.0, 0.0));
        }
        let mut out = Vec::new();
        for k in 0..6 {
            let side = if k % 2 == 0 { Side::Left } else { Side::Right };
            out.extend(core.push_event(contact(1.0 + period * k as f64, side)));
        }
        out.extend(core.finish());
        let steps: Vec<&gait_model::Step> = out
            .iter()
            .filter_map(|o| match o {
                Output::Step(s) => Some(s),
                _ => None,
            })
            .collect();
        assert_eq!(steps.len(), 5, "{period}");
        assert!(steps.iter().all(|s| s.length_m.is_finite() == has_length));
        let bouts = bouts_in(&out);
        let [bout] = bouts.as_slice() else {
            panic!("{period}: {bouts:?}")
        };
        assert!((bout.cadence_steps_per_min - 60.0 / period).abs() < 1e-6);
        assert_eq!(bout.step_length_m.count > 0, has_length);
    }
}

#[test]
fn a_bout_spans_its_steps_not_a_contact_before_a_pause() {
    let mut core = ParameterEstimator::new(EstimatorParams::default());
    for i in 0..=800 {
        let t = i as f64 / 100.0;
        core.push_sample(PelvisSample {
            t_s: t,
            vertical_acc_mps2: bounce(t),
            yaw_rate_radps: 0.0,
            angles_deg: [0.0; 3],
            up_in_sensor: [0.0, 0.0, 1.0],
        });
    }
    // A contact, 2.2 s of standing (longer than a step), then eight steps of 0.55 s.
    let mut out = core.push_event(contact(1.0, Side::Right));
    for k in 0..9 {
        let side = if k % 2 == 0 { Side::Left } else { Side::Right };
        out.extend(core.push_event(contact(3.2 + 0.55 * k as f64, side)));
    }
    out.extend(core.finish());
    let bouts = bouts_in(&out);
    let [bout] = bouts.as_slice() else {
        panic!("{bouts:?}")
    };
    assert_eq!(bout.n_steps, 8);
    assert!((bout.start_s - 3.2).abs() < 1e-9, "{}", bout.start_s);
    assert!(
        (bout.end_s - (3.2 + 8.0 * 0.55)).abs() < 1e-9,
        "{}",
        bout.end_s
    );
    assert!((bout.cadence_steps_per_min - 60.0 / 0.55).abs() < 1e-6);
}

#[test]
fn pelvis_rotation_is_about_the_strides_heading_in_a_curve() {
    // Walking a curve (heading +30°/s) with the pelvis rotating ±4° at the stride period.
    let (step, amplitude) = (0.55, 4.0);
    let stride = 2.0 * step;
    let rotation = |t: f64| amplitude * (2.0 * std::f64::consts::PI * t / stride).sin();
    let mut core = ParameterEstimator::new(EstimatorParams::default());
    for i in 0..=1200 {
        let t = i as f64 / 100.0;
        core.push_sample(PelvisSample {
            t_s: t,
            vertical_acc_mps2: bounce(t),
            yaw_rate_radps: 30f64.to_radians(),
            angles_deg: [0.0, 0.0, 30.0 * t + rotation(t)],
            up_in_sensor: [0.0, 0.0, 1.0],
        });
    }
    let mut out = Vec::new();
    for k in 0..20 {
        let side = if k % 2 == 0 { Side::Right } else { Side::Left };
        out.extend(core.push_event(contact(0.5 + step * k as f64, side)));
    }
    out.extend(core.finish());
    let Some(Output::Bout(bout)) = out.iter().find(|o| matches!(o, Output::Bout(_))) else {
        panic!("no bout: {out:?}")
    };
    assert_eq!(bout.pelvis.len(), 6);
    for c in bout.pelvis.iter().filter(|c| c.angle == "rotation") {
        assert!(c.cycles >= 8, "{c:?}");
        // A right cycle starts at a right contact (t = 0.5 + 2k·step), a left one a step later.
        let start = if c.side == Side::Right {
            0.5
        } else {
            0.5 + step
        };
        for (i, v) in c.mean_deg.iter().enumerate() {
            let expected = rotation(start + stride * i as f64 / 100.0);
            assert!(
                (v - expected).abs() < 0.2,
                "{:?} {i} %: {v} vs {expected}",
                c.side
            );
        }
    }
}

#[test]
fn a_restarted_detector_s_bouts_are_new_bouts_not_late_ones() {
    // A walk of nine contacts (bout 1), 40 s of standing (the bout closes 30 s after its last
    // contact), then the detector restarts: its event numbers and bouts begin again, and its
    // walk is a bout of its own, not late events of the closed bout 1.
    let mut core = ParameterEstimator::new(EstimatorParams::default());
    let mut out = Vec::new();
    let walk = |from: f64| (0..9).map(move |k| from + 0.55 * k as f64);
    let contacts: Vec<(f64, u64)> = walk(1.0).zip(1..).chain(walk(50.0).zip(1..)).collect();
    let mut next = contacts.iter().enumerate().peekable();
    for i in 0..6000 {
        let t = i as f64 / 100.0;
        let walking = t < 7.0 || (49.0..56.0).contains(&t);
        core.push_sample(pelvis(t, if walking { 1.0 } else { 0.0 }, 0.0));
        while let Some((k, &(tc, index))) = next.next_if(|(_, (tc, _))| *tc + 2.0 <= t) {
            let side = if k % 2 == 0 { Side::Left } else { Side::Right };
            out.extend(core.push_event(GaitEvent {
                index,
                ..contact(tc, side)
            }));
        }
    }
    out.extend(core.finish());
    let bouts = bouts_in(&out);
    assert_eq!(bouts.len(), 2, "{:?}", core.counters);
    assert_eq!(bouts[0].n_steps, bouts[1].n_steps);
    assert!(bouts[1].index > bouts[0].index);
    assert_eq!(core.counters.late_events, 0);
    assert_eq!(core.counters.detector_restarts, 1);
}

/// The contacts reported at the impacts' own onsets (0–60 ms after the smoothed onsets, a
/// different delay each step) with their steps' boundaries at the smoothed onsets: the
/// pelvis's excursion, and so each step's length, is integrated between the boundaries, as
/// for contacts at the boundaries themselves; the step times are the contacts'.
#[test]
fn steps_are_divided_at_their_boundaries_and_timed_at_their_contacts() {
    let steps = |delays: &[f64]| {
        let mut core = ParameterEstimator::new(EstimatorParams::default());
        for i in 0..=1000 {
            core.push_sample(pelvis(i as f64 / 100.0, 1.0, 0.0));
        }
        let mut out = Vec::new();
        for (k, delay) in delays.iter().enumerate() {
            let side = if k % 2 == 0 { Side::Left } else { Side::Right };
            let boundary = 1.0 + 0.55 * k as f64;
            out.extend(core.push_event(GaitEvent {
                t_s: boundary + delay,
                boundary_s: boundary,
                ..contact(boundary, side)
            }));
        }
        out.extend(core.finish());
        out.into_iter()
            .filter_map(|o| match o {
                Output::Step(s) => Some(s),
                _ => None,
            })
            .collect::<Vec<_>>()
    };
    let at_boundaries = steps(&[0.0; 9]);
    let delays = [0.0, 0.06, 0.02, 0.05, 0.0, 0.04, 0.01, 0.06, 0.03];
    let at_impacts = steps(&delays);
    assert_eq!(at_impacts.len(), 8);
    assert_eq!(at_impacts.len(), at_boundaries.len());
    for (k, (s, b)) in at_impacts.iter().zip(&at_boundaries).enumerate() {
        assert_eq!(s.length_m, b.length_m, "step {k}");
        assert_eq!(s.excursion_m, b.excursion_m, "step {k}");
        assert!(
            (s.start_s - (b.start_s + delays[k])).abs() < 1e-12,
            "step {k}"
        );
        let duration = 0.55 + delays[k + 1] - delays[k];
        assert!((s.duration_s - duration).abs() < 1e-12, "step {k}");
    }
}
