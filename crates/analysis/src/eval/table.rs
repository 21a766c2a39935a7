//! The evaluation as a readable table.
use std::fmt::Write as _;

use super::score::{Agreement, Errors, Score, TrialScore, mean, median};
use super::{SIDE_LAG_S, SYSTEMS, TOLERANCE_S, WB_OVERLAP};

pub fn format_table(results: &[TrialScore]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<22} {:<11} {:>5} {:>5} {:>5} {:>6} {:>5} {:>6} {:>5} | {:>7} {:>7} {:>7} {:>7} {:>7} | {:>6} {:>6} {:>6}",
        "trial",
        "reference",
        "IC P",
        "IC R",
        "IC F1",
        "IC ms",
        "FC F1",
        "FC ms",
        "L/R",
        "SL m",
        "dur s",
        "v m/s",
        "stance",
        "swing",
        "cad",
        "WS",
        "SLbout"
    );
    let f = |v: f64, p: usize| {
        if v.is_finite() {
            format!("{v:.p$}")
        } else {
            "-".into()
        }
    };
    let row = |s: &mut String, trial: &str, system: &str, sc: &Score| {
        let (i, fc) = (&sc.initial_contacts, &sc.final_contacts);
        let _ = writeln!(
            s,
            "{:<22} {:<11} {:>5} {:>5} {:>5} {:>6} {:>5} {:>6} {:>5} | {:>7} {:>7} {:>7} {:>7} {:>7} | {:>6} {:>6} {:>6}",
            trial,
            system,
            f(i.precision(), 2),
            f(i.recall(), 2),
            f(i.f1(), 2),
            f(i.timing_ms(), 0),
            f(fc.f1(), 2),
            f(fc.timing_ms(), 0),
            f(i.lr_accuracy(), 2),
            f(sc.stride_length_m.mae(), 3),
            f(sc.stride_duration_s.mae(), 3),
            f(sc.stride_speed_mps.mae(), 3),
            f(sc.stance_s.mae(), 3),
            f(sc.swing_s.mae(), 3),
            f(sc.bout_cadence_spm.mae(), 1),
            f(sc.bout_speed_mps.mae(), 3),
            f(sc.bout_stride_length_m.mae(), 3)
        );
    };
    for r in results {
        row(&mut s, &r.trial, &r.system, &r.score);
    }
    // A bout-level comparison's three figures, as every bout-level line prints them.
    let bout_figures = |cadence: &Errors, speed: &Errors, length: &Errors| {
        format!(
            "cadence MAE {} steps/min (bias {}), walking speed MAE {} m/s (bias {}), stride length MAE {} m (bias {})",
            f(cadence.mae(), 1),
            f(cadence.bias(), 1),
            f(speed.mae(), 3),
            f(speed.bias(), 3),
            f(length.mae(), 3),
            f(length.bias(), 3)
        )
    };
    let tests: Vec<String> = {
        let mut t: Vec<String> = results
            .iter()
            .filter_map(|r| r.trial.split('_').nth(1).map(str::to_owned))
            .collect();
        t.sort();
        t.dedup();
        t
    };
    for system in SYSTEMS {
        if !results.iter().any(|r| r.system == system) {
            continue;
        }
        for test in &tests {
            let mut group = Score::default();
            for r in results
                .iter()
                .filter(|r| r.system == system && r.trial.split('_').nth(1) == Some(test))
            {
                group.add(&r.score);
            }
            row(&mut s, &format!("{test} (pooled)"), system, &group);
        }
        let mut all = Score::default();
        for r in results.iter().filter(|r| r.system == system) {
            all.add(&r.score);
        }
        row(&mut s, "ALL (pooled)", system, &all);
        let _ = writeln!(
            s,
            "  {system}: inside the reference bouts (block level): {}",
            bout_figures(
                &all.in_bout_cadence_spm,
                &all.in_bout_speed_mps,
                &all.in_bout_stride_length_m
            )
        );
        let levels: Vec<String> = all
            .initial_contacts
            .side_calibration()
            .into_iter()
            .filter(|l| l.2 > 0)
            .map(|(from, to, n, right)| {
                format!(
                    "{from:.2}–{:.2}: {n} ({:.0} % right)",
                    to.min(1.0),
                    100.0 * right as f64 / n as f64
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "  {system}: initial contacts by side confidence: {}",
            levels.join(", ")
        );
        let _ = writeln!(
            s,
            "  {system}: initial contacts of ours 0.5–3 s before a trial's first reference contact (not scored; from standing, weight shifts taken for steps): {}",
            all.initial_contacts.before_walk
        );
        let _ = writeln!(
            s,
            "  {system}: reference strides without a stride of ours: {} of {}, mean speed {} m/s (those we found: {} m/s); our bout speed against the reference's mean over only the strides we found: MAE {} m/s (bias {}): the rest of the bout speed error is the strides we miss",
            all.missed_stride_speeds_mps.len(),
            all.missed_stride_speeds_mps.len() + all.found_stride_speeds_mps.len(),
            f(mean(&all.missed_stride_speeds_mps), 2),
            f(mean(&all.found_stride_speeds_mps), 2),
            f(all.bout_speed_found_strides_mps.mae(), 3),
            f(all.bout_speed_found_strides_mps.bias(), 3)
        );
        let _ = writeln!(
            s,
            "  {system}: bouts matched as Mobilise-D's published figures match them (overlap ≥ {:.0} % of both bouts): {}/{}; {}",
            100.0 * WB_OVERLAP,
            all.bouts_matched_wb,
            all.bouts_reference,
            bout_figures(
                &all.wb_cadence_spm,
                &all.wb_speed_mps,
                &all.wb_stride_length_m
            )
        );
        let _ = writeln!(
            s,
            "  {system}: per trial (Mobilise-D's combined evaluation: the median over a trial's bouts, ours against the reference's; {} trials): {}",
            all.trial_cadence_spm.errors.len(),
            bout_figures(
                &all.trial_cadence_spm,
                &all.trial_speed_mps,
                &all.trial_stride_length_m
            )
        );
        let _ = writeln!(
            s,
            "  {system}: the reference's own contacts summarised as our bouts are (steps up to the estimator's longest step, first and last left out): cadence MAE {} steps/min (bias {}) against its cadence (the mean over its strides of 120 / stride time): with no detection error at all, the two definitions of a bout's cadence differ by this much",
            f(all.reference_contacts_cadence_spm.mae(), 1),
            f(all.reference_contacts_cadence_spm.bias(), 1)
        );
        let _ = writeln!(
            s,
            "  {system}: bias (ours − reference): stride length {} m, stride duration {} s, speed {} m/s, stance {} s, swing {} s; bout cadence {} steps/min, speed {} m/s; IC timing bias {} ms; bouts matched {}/{}",
            f(all.stride_length_m.bias(), 3),
            f(all.stride_duration_s.bias(), 3),
            f(all.stride_speed_mps.bias(), 3),
            f(all.stance_s.bias(), 3),
            f(all.swing_s.bias(), 3),
            f(all.bout_cadence_spm.bias(), 1),
            f(all.bout_speed_mps.bias(), 3),
            f(1000.0 * mean(&all.initial_contacts.error_s), 0),
            all.bouts_matched,
            all.bouts_reference
        );
    }
    // The two references against each other, matched as ours are: how far apart two gold
    // standards already are.
    let mut groups: Vec<(String, Agreement)> = tests
        .iter()
        .map(|t| (t.clone(), Agreement::default()))
        .collect();
    groups.push(("all".into(), Agreement::default()));
    for r in results {
        let Some(g) = &r.references else { continue };
        for (test, total) in groups.iter_mut() {
            if test == "all" || r.trial.split('_').nth(1) == Some(test.as_str()) {
                total.add(g);
            }
        }
    }
    for (test, g) in groups
        .iter()
        .filter(|(_, g)| !g.bout_cadence_spm.errors.is_empty())
    {
        let _ = writeln!(
            s,
            "  Stereophoto against INDIP ({test}): stride length MAE {} m ({} strides); per bout cadence {} steps/min, walking speed {} m/s, stride length {} m ({} bouts)",
            f(g.stride_length_m.mae(), 3),
            g.stride_length_m.errors.len(),
            f(g.bout_cadence_spm.mae(), 1),
            f(g.bout_speed_mps.mae(), 3),
            f(g.bout_stride_length_m.mae(), 3),
            g.bout_cadence_spm.errors.len()
        );
        let lag = |e: &Errors| -1000.0 * median(&e.errors);
        let signed = |v: f64| {
            if v.is_finite() {
                format!("{v:+.0}")
            } else {
                "-".into()
            }
        };
        let mut both_feet = g.initial_contact_left_s.clone();
        both_feet.add(&g.initial_contact_right_s);
        let _ = writeln!(
            s,
            "  Stereophoto against INDIP ({test}): initial contacts timing MAE {} ms ({} contacts), median INDIP − Stereophoto {} ms (left), {} ms (right)",
            f(1000.0 * both_feet.mae(), 0),
            both_feet.errors.len(),
            signed(lag(&g.initial_contact_left_s)),
            signed(lag(&g.initial_contact_right_s))
        );
    }
    // One foot whose contacts the two references put apart: the timing error against either
    // reference there is theirs as much as ours.
    for r in results {
        let Some(g) = &r.references else { continue };
        for (side, e) in [
            ("left", &g.initial_contact_left_s),
            ("right", &g.initial_contact_right_s),
        ] {
            let lag = -median(&e.errors);
            if e.errors.len() >= 3 && lag.abs() >= SIDE_LAG_S {
                let _ = writeln!(
                    s,
                    "  {}: INDIP's {side} contacts {} ms {} Stereophoto's (median of {})",
                    r.trial,
                    f(1000.0 * lag.abs(), 0),
                    if lag > 0.0 { "after" } else { "before" },
                    e.errors.len()
                );
            }
        }
    }
    // Walks of known length, once per trial.
    let mut walks: Vec<(&str, f64, f64)> = Vec::new();
    for r in results {
        if let Some((ours, known)) = r.known_distance
            && !walks.iter().any(|w| w.0 == r.trial)
        {
            walks.push((&r.trial, ours, known));
        }
    }
    if !walks.is_empty() {
        let errors: Vec<f64> = walks
            .iter()
            .map(|(_, ours, known)| 100.0 * (ours - known) / known)
            .collect();
        let each: Vec<String> = walks
            .iter()
            .zip(&errors)
            .map(|((trial, ours, known), e)| format!("{trial} {ours:.1} of {known} m ({e:+.0} %)"))
            .collect();
        let _ = writeln!(
            s,
            "known distance (the reported bouts' steps against the walk's length): mean abs. error {:.1} %; {}",
            mean(&errors.iter().map(|e| e.abs()).collect::<Vec<_>>()),
            each.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "MAE columns: SL/dur/v/stance/swing per matched stride; cad/WS/SLbout per matched bout. Contacts matched within ±{TOLERANCE_S} s."
    );
    s
}
