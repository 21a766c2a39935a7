//! Pairing what we found with what the reference says: contacts one to one within the
//! tolerance, bouts by overlap, strides by their nearest start.
use gait_model::Side;

use super::TOLERANCE_S;
use super::reference::{RefBout, RefStride, parse_side};
use super::score::Agreement;

/// One-to-one matching of detected to reference times within the tolerance, closest first.
pub(super) fn match_times(ours: &[f64], reference: &[f64]) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, a) in ours.iter().enumerate() {
        for (j, b) in reference.iter().enumerate() {
            let d = (a - b).abs();
            if d <= TOLERANCE_S {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (mut used_a, mut used_b) = (vec![false; ours.len()], vec![false; reference.len()]);
    let mut out = Vec::new();
    for (_, i, j) in pairs {
        if !used_a[i] && !used_b[j] {
            used_a[i] = true;
            used_b[j] = true;
            out.push((i, j));
        }
    }
    out
}

/// The item whose span overlaps [start, end] most, and by how much, if any overlaps it.
pub(super) fn most_overlapping<T>(
    items: impl IntoIterator<Item = T>,
    span: impl Fn(&T) -> (f64, f64),
    (start, end): (f64, f64),
) -> Option<(T, f64)> {
    items
        .into_iter()
        .map(|o| {
            let (a, b) = span(&o);
            let overlap = (b.min(end) - a.max(start)).max(0.0);
            (o, overlap)
        })
        .filter(|(_, overlap)| *overlap > 0.0)
        .max_by(|x, y| x.1.total_cmp(&y.1))
}

/// The item whose span has both ends within the contacts' tolerance of [start, end], the
/// closest one.
pub(super) fn nearest_stride<T>(
    items: impl IntoIterator<Item = T>,
    span: impl Fn(&T) -> Option<(f64, f64)>,
    (start, end): (f64, f64),
) -> Option<T> {
    let distance = |o: &T| {
        span(o)
            .filter(|(a, b)| (a - start).abs() <= TOLERANCE_S && (b - end).abs() <= TOLERANCE_S)
            .map(|(a, b)| (a - start).abs() + (b - end).abs())
    };
    items
        .into_iter()
        .filter_map(|o| distance(&o).map(|d| (o, d)))
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .map(|(o, _)| o)
}

/// Stereophoto against INDIP: strides whose ends agree within the contacts' tolerance, and each
/// INDIP bout against the Stereophoto bout that overlaps it most (as our bouts are matched).
pub(super) fn agreement(indip: &[RefBout], stereo: &[RefBout]) -> Agreement {
    let mut g = Agreement::default();
    let contacts = |bouts: &[RefBout]| -> Vec<(f64, Side)> {
        bouts
            .iter()
            .flat_map(|b| &b.initial_contacts)
            .filter_map(|c| c.t_s.map(|t| (t, parse_side(&c.side))))
            .collect()
    };
    let (ci, cs) = (contacts(indip), contacts(stereo));
    let times = |c: &[(f64, Side)]| c.iter().map(|x| x.0).collect::<Vec<_>>();
    for (i, j) in match_times(&times(&cs), &times(&ci)) {
        let errors = match ci[j].1 {
            Side::Left => &mut g.initial_contact_left_s,
            Side::Right => &mut g.initial_contact_right_s,
            Side::Unknown => continue,
        };
        errors.push(cs[i].0, Some(ci[j].0));
    }
    let ends = |o: &&RefStride| o.start_s.zip(o.end_s);
    for r in indip.iter().flat_map(|b| &b.strides) {
        let Some(span) = ends(&r) else { continue };
        if let Some(o) = nearest_stride(stereo.iter().flat_map(|b| &b.strides), ends, span) {
            g.stride_length_m
                .push(o.length_m.unwrap_or(f64::NAN), r.length_m);
        }
    }
    for r in indip {
        let Some((o, _)) = most_overlapping(stereo, |o| (o.start_s, o.end_s), (r.start_s, r.end_s))
        else {
            continue;
        };
        let value = |v: Option<f64>| v.unwrap_or(f64::NAN);
        g.bout_cadence_spm
            .push(value(o.cadence_steps_per_min), r.cadence_steps_per_min);
        g.bout_speed_mps
            .push(value(o.walking_speed_mps), r.walking_speed_mps);
        g.bout_stride_length_m
            .push(value(o.avg_stride_length_m), r.avg_stride_length_m);
    }
    g
}
