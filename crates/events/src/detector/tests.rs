use super::*;
use gait_model::EventKind;

/// Sides of the initial contacts of a synthetic walk: a vertical bounce at the step period
/// (contacts where it rises fastest, t = k·T) and the pelvis's yaw oscillation at the stride
/// period, +20 °/s at right contacts and −20 °/s at left ones, with a 170° turn on top.
fn sides_of_a_turning_walk() -> Vec<(f64, Side)> {
    turning_walk(|_| false).0
}

/// The turning walk at 100 Hz without the samples `lost` says, and the detector's counters.
fn turning_walk(lost: impl Fn(usize) -> bool) -> (Vec<(f64, Side)>, DetectorCounters) {
    turning_walk_with(DetectorParams::default(), lost, |_| 0.0)
}

/// The turning walk with `params`, and `jolt(t)` (rad/s) added to its yaw rate.
fn turning_walk_with(
    params: DetectorParams,
    lost: impl Fn(usize) -> bool,
    jolt: impl Fn(f64) -> f64,
) -> (Vec<(f64, Side)>, DetectorCounters) {
    let step = 0.55;
    let pi = std::f64::consts::PI;
    let mut core = EventDetector::new(params);
    let mut out = Vec::new();
    for i in (0..3000).filter(|&i| !lost(i)) {
        let t = i as f64 / 100.0;
        let turn = 90f64.to_radians() * (-(t - 15.0).powi(2) / (2.0 * 0.75f64.powi(2))).exp();
        out.extend(core.push(MotionSample {
            t_s: t,
            vertical_acc_mps2: 1.5 * (2.0 * pi * t / step).sin(),
            yaw_rate_radps: 20f64.to_radians() * (pi * t / step).cos() + turn + jolt(t),
        }));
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

#[test]
fn a_contact_with_a_disturbed_yaw_rate_is_outvoted_by_its_neighbours() {
    // A jolt of the pelvis against its sway at the contact of step 20 (t = 11 s, a right one).
    let jolt = |t: f64| -60f64.to_radians() * (-(t - 11.0).powi(2) / (2.0 * 0.08f64.powi(2))).exp();
    let side_at = |contacts: &[(f64, Side)], at: f64| {
        contacts
            .iter()
            .find(|(t, _)| (t - at).abs() < 0.1)
            .map(|c| c.1)
    };
    let alone = DetectorParams {
        side_vote_contacts: 0,
        ..DetectorParams::default()
    };
    let (own, counters) = turning_walk_with(alone, |_| false, jolt);
    assert_eq!(
        side_at(&own, 11.0),
        Some(Side::Left),
        "the jolt must fool the contact alone"
    );
    assert_eq!(counters.sides_outvoted, 0);
    let (voted, counters) = turning_walk_with(DetectorParams::default(), |_| false, jolt);
    assert_eq!(side_at(&voted, 11.0), Some(Side::Right), "{voted:?}");
    assert_eq!(counters.sides_outvoted, 1);
    // Every contact is still published once, in time order.
    assert_eq!(voted.len(), own.len());
    assert!(voted.windows(2).all(|w| w[0].0 < w[1].0));
}

#[test]
fn no_vote_across_a_pause_that_may_hide_a_missed_contact() {
    let p = DetectorParams::default();
    let mut core = EventDetector::new(p);
    let mut out = Vec::new();
    // Contacts 0.55 s apart, then one 1.2 s later (more than 1.5 step periods): the last one
    // stands on its own evidence though the two before it would outvote it.
    for (t, band) in [
        (1.0, 1.0),
        (1.55, -1.0),
        (2.1, 1.0),
        (2.65, -1.0),
        (3.85, -0.1),
    ] {
        core.initial_contact(t, band, 0.55, t, &mut out);
    }
    out.extend(core.finish());
    let sides: Vec<Side> = out
        .iter()
        .filter_map(|d| match d {
            Detection::Event(e) if e.kind == EventKind::InitialContact => Some(e.side),
            _ => None,
        })
        .collect();
    use Side::*;
    assert_eq!(sides, [Right, Left, Right, Left, Left]);
}

#[test]
fn side_confidence_is_the_share_of_the_vote() {
    let mut core = EventDetector::new(DetectorParams::default());
    let mut out = Vec::new();
    // Alternating contacts 0.55 s apart; the third one's own evidence is weak and wrong.
    for i in 0..9 {
        let t = 1.0 + 0.55 * i as f64;
        let right = i % 2 == 0;
        let band = match (i, right) {
            (2, _) => -0.5,
            (_, true) => 1.0,
            (_, false) => -1.0,
        };
        core.initial_contact(t, band, 0.55, t, &mut out);
    }
    out.extend(core.finish());
    let ics: Vec<GaitEvent> = out
        .iter()
        .filter_map(|d| match d {
            Detection::Event(e) if e.kind == EventKind::InitialContact => Some(*e),
            _ => None,
        })
        .collect();
    assert_eq!(ics.len(), 9);
    assert_eq!(ics[2].side, Side::Right, "outvoted");
    // Its vote: 4 of the 4.5 weight less its own 0.5 against → 0.5 + 0.5 · 3.5 / 4.5.
    assert!((ics[2].side_confidence - (0.5 + 0.5 * 3.5 / 4.5)).abs() < 1e-12);
    for (i, e) in ics.iter().enumerate() {
        assert!((0.5..=1.0).contains(&e.side_confidence), "{i}: {e:?}");
        // Those that hear the disturbed contact (two either side) are less sure; the rest
        // are unanimous.
        if i <= 4 {
            assert!(e.side_confidence < 1.0, "{i}: {e:?}");
        } else {
            assert_eq!(e.side_confidence, 1.0, "{i}");
        }
    }
}
