use super::*;
use gait_model::EventKind;

/// Sides of the initial contacts of a synthetic walk ([`walking_sample`]) with a 170° turn on
/// top of its yaw rate.
fn sides_of_a_turning_walk() -> Vec<(f64, Side)> {
    turning_walk(|_| false).0
}

/// The turning walk at 100 Hz without the samples `lost` says, and the detector's counters.
fn turning_walk(lost: impl Fn(usize) -> bool) -> (Vec<(f64, Side)>, DetectorCounters) {
    let mut core = EventDetector::new(DetectorParams::default());
    let mut out = Vec::new();
    for i in (0..3000).filter(|&i| !lost(i)) {
        let t = i as f64 / 100.0;
        let turn = 90f64.to_radians() * (-(t - 15.0).powi(2) / (2.0 * 0.75f64.powi(2))).exp();
        let mut s = walking_sample(t, 0.55);
        s.yaw_rate_radps += turn;
        out.extend(core.push(s));
    }
    out.extend(core.finish());
    let contacts = out
        .into_iter()
        .filter_map(|d| match d {
            Detection::Event(e) if e.kind == EventKind::InitialContact => Some((e.t_s, e.side)),
            _ => None,
        })
        .collect();
    (contacts, core.counters)
}

#[test]
fn lost_samples_are_filled_and_a_long_gap_cuts_the_stream() {
    let (all, _) = turning_walk(|_| false);
    // Drop-outs of 5–25 samples every 2 s (8 % lost), away from the contacts (k·0.55 s).
    let lost = |i: usize| {
        let in_cycle = i % 200;
        (100..100 + 5 + (i / 200) % 21).contains(&in_cycle)
    };
    let (gappy, counters) = turning_walk(lost);
    let expected: u64 = (0..3000).filter(|&i| lost(i)).count() as u64;
    assert_eq!(counters.interpolated_samples, expected);
    assert_eq!(counters.long_gaps, 0);
    // Every contact whose impact was received is found where it was, with its side.
    let received: Vec<&(f64, Side)> = all
        .iter()
        .filter(|(t, _)| {
            (0..40).all(|d| !lost(((t * 100.0).round() as usize + d).saturating_sub(20)))
        })
        .collect();
    assert!(received.len() > 30, "{received:?}");
    for (t, side) in received {
        assert!(
            gappy
                .iter()
                .any(|(u, s)| (u - t).abs() <= 0.011 && s == side),
            "contact at {t} s lost: {gappy:?}"
        );
    }
    // 1.5 s without samples: counted, walking resumes after it.
    let (cut, counters) = turning_walk(|i| (1000..1150).contains(&i));
    assert_eq!((counters.long_gaps, counters.interpolated_samples), (1, 0));
    assert!(cut.iter().any(|(t, _)| *t > 14.0) && cut.iter().any(|(t, _)| *t < 9.0));
}

#[test]
fn sides_alternate_through_a_turn() {
    let contacts = sides_of_a_turning_walk();
    assert!(contacts.len() > 40, "{contacts:?}");
    for (t, side) in &contacts {
        // Right at even multiples of the step period, left at odd ones.
        let k = (t / 0.55).round() as i64;
        let expected = if k % 2 == 0 { Side::Right } else { Side::Left };
        assert_eq!(*side, expected, "contact at {t} s (step {k}): {contacts:?}");
    }
}

/// The initial contacts a chain of contacts 0.55 s apart gets, each given (t, sway evidence
/// towards the right foot, yaw band): a detector in body axes, or one that learns the sway's
/// direction from the yaw rate. No pendulum evidence.
fn chain(body_axes: bool, p: DetectorParams, contacts: &[(f64, f64, f64)]) -> Vec<GaitEvent> {
    chain_with_pendulum(body_axes, p, contacts, 0.0).0
}

/// [`chain`] with each step's pendulum product `backwards` (± 30 %, alternating) along −x, the
/// body's backwards (up +z, right −y), and the detector's counters.
fn chain_with_pendulum(
    body_axes: bool,
    p: DetectorParams,
    contacts: &[(f64, f64, f64)],
    backwards: f64,
) -> (Vec<GaitEvent>, super::DetectorCounters) {
    let mut core = EventDetector::new(p);
    if body_axes {
        core.use_body_axes();
    }
    let mut out = Vec::new();
    for (i, &(t, sway, yaw)) in contacts.iter().enumerate() {
        // Right is −y in body axes.
        let size = if i % 2 == 0 { 1.3 } else { 0.7 };
        let cues = super::sides::SideEvidence {
            yaw_band: yaw,
            sway: [0.0, -sway, 0.0],
            pendulum: [-backwards * size, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
        };
        core.initial_contact(t, t, cues, 0.55, 1.0, t, &mut out);
    }
    out.extend(core.finish());
    let ics = out
        .iter()
        .filter_map(|d| match d {
            Detection::Event(e) if e.kind == EventKind::InitialContact => Some(*e),
            _ => None,
        })
        .collect();
    (ics, core.counters)
}

/// Alternating contacts (right first), every evidence ±1 but the third one's, whose sway is
/// weak and wrong (−0.5); the yaw rate `yaw_sign` times the sway.
fn disturbed_walk(n: usize, yaw_sign: f64) -> Vec<(f64, f64, f64)> {
    (0..n)
        .map(|i| {
            let sway = match (i, i % 2 == 0) {
                (2, _) => -0.5,
                (_, true) => 1.0,
                (_, false) => -1.0,
            };
            (1.0 + 0.55 * i as f64, sway, yaw_sign * sway)
        })
        .collect()
}

#[test]
fn a_contact_with_a_disturbed_sway_is_outvoted_by_its_neighbours() {
    let alone = DetectorParams {
        side_vote_contacts: 0,
        ..DetectorParams::default()
    };
    let own = chain(true, alone, &disturbed_walk(9, 1.0));
    assert_eq!(
        own[2].side,
        Side::Left,
        "the disturbance must fool the contact alone"
    );
    let voted = chain(true, DetectorParams::default(), &disturbed_walk(9, 1.0));
    assert_eq!(voted[2].side, Side::Right, "{voted:?}");
    assert_eq!(voted.len(), own.len());
    for (i, e) in voted.iter().enumerate() {
        let expected = if i % 2 == 0 { Side::Right } else { Side::Left };
        assert_eq!(e.side, expected, "{i}");
    }
}

#[test]
fn no_vote_across_a_pause_that_may_hide_a_missed_contact() {
    // Contacts 0.55 s apart, then one 1.2 s later (more than 1.5 step periods): the last one
    // stands on its own evidence though the one before it would outvote it.
    let contacts = [
        (1.0, 1.0, 1.0),
        (1.55, -1.0, -1.0),
        (2.1, 1.0, 1.0),
        (2.65, -1.0, -1.0),
        (3.85, -0.1, -0.1),
    ];
    let sides: Vec<Side> = chain(true, DetectorParams::default(), &contacts)
        .iter()
        .map(|e| e.side)
        .collect();
    use Side::*;
    assert_eq!(sides, [Right, Left, Right, Left, Left]);
}

#[test]
fn side_confidence_is_the_share_of_the_vote_and_the_sureness_of_the_sign() {
    let ics = chain(true, DetectorParams::default(), &disturbed_walk(20, 1.0));
    assert_eq!(ics.len(), 20);
    for (i, e) in ics.iter().enumerate() {
        assert!((0.5..=1.0).contains(&e.side_confidence), "{i}: {e:?}");
    }
    // The outvoted contact and those that hear it are less sure than the unanimous ones…
    assert!(ics[2].side_confidence < 0.8, "{:?}", ics[2]);
    assert!(ics[1].side_confidence < ics[5].side_confidence);
    // …which, the axes known and the yaw rate agreeing, become sure as the walk goes on.
    assert!(ics[19].side_confidence > 0.98, "{:?}", ics[19]);
    assert!(ics[19].side_confidence > ics[5].side_confidence);
}

#[test]
fn a_sign_only_the_yaw_rate_gives_is_never_surer_than_the_yaw_rule() {
    // Without body axes and without the pendulum's evidence the session's sign comes from the
    // yaw rate: a person whose pelvis yaws the other way would be reversed, so no contact is
    // surer than the share of people for whom the yaw rule holds.
    let ics = chain(false, DetectorParams::default(), &disturbed_walk(20, 1.0));
    for (i, e) in ics.iter().enumerate() {
        let expected = if i % 2 == 0 { Side::Right } else { Side::Left };
        assert_eq!(e.side, expected, "{i}");
        assert!(
            e.side_confidence <= super::sides::YAW_SIGN_HOLDS,
            "{i}: {e:?}"
        );
    }
    assert!(ics[19].side_confidence > 0.8, "{:?}", ics[19]);
}

#[test]
fn the_pendulum_turns_over_a_sign_the_yaw_rule_gets_wrong() {
    // No axes; this person's pelvis yaws against McCamley's rule at every contact, so the sway's
    // direction is learned reversed, but each step's pendulum product points backwards of the
    // forward that the reversed right implies: the sides are the feet's, none of them sure (the
    // two cues disagree), every one counted as against the yaw rule.
    let (ics, counters) = chain_with_pendulum(
        false,
        DetectorParams::default(),
        &disturbed_walk(20, -1.0),
        1.0,
    );
    assert_eq!(ics.len(), 20);
    for (i, e) in ics.iter().enumerate().skip(1) {
        let expected = if i % 2 == 0 { Side::Right } else { Side::Left };
        assert_eq!(e.side, expected, "{i}");
        assert!(e.side_confidence < 0.8, "{i}: {e:?}");
    }
    assert!(counters.sides_against_yaw_rule >= 19, "{counters:?}");
    // The same walk with the yaw rule holding: both cues agree, and the sides become surer
    // than the yaw rule alone can make them.
    let (ics, counters) = chain_with_pendulum(
        false,
        DetectorParams::default(),
        &disturbed_walk(20, 1.0),
        1.0,
    );
    assert_eq!(counters.sides_against_yaw_rule, 0);
    assert!(ics[19].side_confidence > 0.95, "{:?}", ics[19]);
}

#[test]
fn a_person_whose_yaw_rate_disagrees_with_the_axes_shows_as_unsure() {
    // Body axes, but this person's yaw rate says the other side at every contact (an atypical
    // pelvis rotation, or axes given wrong): the sides follow the sway, and none is sure.
    let ics = chain(true, DetectorParams::default(), &disturbed_walk(20, -1.0));
    for (i, e) in ics.iter().enumerate() {
        let expected = if i % 2 == 0 { Side::Right } else { Side::Left };
        assert_eq!(e.side, expected, "{i}");
        assert!(e.side_confidence < 0.8, "{i}: {e:?}");
    }
}

/// Standing still, then a weight shift (a small acceleration bump and a sway towards the
/// stance foot) 0.55 s before the first step of a walk at 0.55 s per step: the initial
/// contacts and the detector's counters, with the given parameters.
fn walk_from_standing(p: DetectorParams) -> (Vec<f64>, DetectorCounters) {
    let mut core = EventDetector::new(p);
    let mut out = Vec::new();
    let (shift_s, walk_s) = (5.6, 6.0);
    for i in 0..2000 {
        let t = i as f64 / 100.0;
        let s = if t < walk_s {
            let bump = (-(t - shift_s).powi(2) / (2.0 * 0.08f64.powi(2))).exp();
            MotionSample {
                t_s: t,
                vertical_acc_mps2: 0.3 * bump,
                yaw_rate_radps: 0.0,
                horizontal_acc_mps2: [0.0, 0.1 * bump, 0.0],
                up_in_sensor: [0.0, 0.0, 1.0],
            }
        } else {
            walking_sample(t - walk_s, 0.55)
        };
        out.extend(core.push(MotionSample { t_s: t, ..s }));
    }
    out.extend(core.finish());
    let contacts = out
        .into_iter()
        .filter_map(|d| match d {
            Detection::Event(e) if e.kind == EventKind::InitialContact => Some(e.t_s),
            _ => None,
        })
        .collect();
    (contacts, core.counters)
}

#[test]
fn the_weight_shift_before_the_first_step_is_not_a_contact() {
    let keep_all = DetectorParams {
        initiation_ratio: 0.0,
        ..DetectorParams::default()
    };
    let (all, _) = walk_from_standing(keep_all);
    // Without the test the shift is taken for a contact (the test below can fail).
    assert!(all.first().is_some_and(|t| *t < 5.9), "{all:?}");
    let (contacts, counters) = walk_from_standing(DetectorParams::default());
    assert_eq!(counters.initiation_dropped, 1, "{contacts:?}");
    // The walk's contacts are the same, the shift's gone.
    let walking: Vec<f64> = all.iter().copied().filter(|t| *t >= 5.9).collect();
    assert_eq!(contacts, walking);
    assert!(contacts.len() > 20, "{contacts:?}");
}

/// The synthetic walk with a sharp impact 50 ms after each cycle's start (a 20-ms jump of
/// 4 m/s², as a heel strike's): the contact is reported at the impact, its step boundary stays
/// at the smoothed onset (the same as with the refinement off, where both are that onset).
#[test]
fn a_contact_is_the_impacts_own_onset_and_its_boundary_the_smoothed_one() {
    let contacts = |params: DetectorParams| {
        let mut core = EventDetector::new(params);
        let mut out = Vec::new();
        for i in 0..2000 {
            let t = i as f64 / 100.0;
            let mut s = walking_sample(t, 0.55);
            let after = (t / 0.55).fract() * 0.55 - 0.05;
            if (0.0..0.02).contains(&after) {
                s.vertical_acc_mps2 += 4.0 * after / 0.02;
            } else if (0.02..0.1).contains(&after) {
                s.vertical_acc_mps2 += 4.0 * (1.0 - (after - 0.02) / 0.08);
            }
            out.extend(core.push(s));
        }
        out.extend(core.finish());
        out.into_iter()
            .filter_map(|d| match d {
                Detection::Event(e) if e.kind == EventKind::InitialContact => Some(e),
                _ => None,
            })
            .collect::<Vec<_>>()
    };
    let refined = contacts(DetectorParams::default());
    let smoothed = contacts(DetectorParams {
        impact_smoothing_fraction: 0.0,
        ..DetectorParams::default()
    });
    assert!(refined.len() > 25, "{} contacts", refined.len());
    assert_eq!(refined.len(), smoothed.len());
    for (r, s) in refined.iter().zip(&smoothed).skip(3) {
        assert_eq!(r.boundary_s, s.boundary_s, "{r:?}");
        assert_eq!(s.t_s, s.boundary_s, "{s:?}");
        // Near the impact's steepest rise (60 ms into the cycle; σ = 35 ms blurs it by a
        // sample or two), nearer than the smoothed onset.
        let impact = (r.t_s / 0.55).floor() * 0.55 + 0.06;
        assert!((r.t_s - impact).abs() <= 0.025, "{r:?}: impact at {impact}");
        assert!(
            (r.t_s - impact).abs() < (r.boundary_s - impact).abs(),
            "{r:?}"
        );
    }
}
