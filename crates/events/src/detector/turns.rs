//! Turns (El-Gohary et al. 2014, as in mobgap's TdElGohary): the smoothed yaw rate above a bound
//! for long enough, with a peak rate and an angle large enough.
use gait_model::Turn;

use super::{Detection, EventDetector, OpenTurn};

impl EventDetector {
    /// The turns of samples `ia..ib` of the window, whose smoothed yaw rates are `rates`.
    pub(super) fn turns(
        &mut self,
        t: &[f64],
        rates: &[f64],
        fs: f64,
        ia: usize,
        ib: usize,
        out: &mut Vec<Detection>,
    ) {
        let p = self.p;
        for (i, &rate) in (ia..ib.min(t.len())).zip(rates) {
            let rate_dps = rate.to_degrees();
            let dt = if i > 0 { t[i] - t[i - 1] } else { 1.0 / fs };
            if rate_dps.abs() > p.turn_bound_dps {
                let same_direction = self.turn.is_some_and(|o| {
                    o.angle_rad.signum() == rate_dps.signum() || o.angle_rad == 0.0
                });
                if !same_direction && let Some(o) = self.turn.take() {
                    self.close_turn(o, out);
                }
                let o = self.turn.get_or_insert(OpenTurn {
                    start_s: t[i],
                    last_s: t[i],
                    angle_rad: 0.0,
                    peak_dps: 0.0,
                });
                o.angle_rad += rate * dt;
                o.peak_dps = o.peak_dps.max(rate_dps.abs());
                o.last_s = t[i];
            } else if let Some(o) = self.turn.take() {
                self.close_turn(o, out);
            }
        }
    }

    pub(super) fn close_turn(&mut self, o: OpenTurn, out: &mut Vec<Detection>) {
        let p = self.p;
        let duration = o.last_s - o.start_s;
        let angle = o.angle_rad.to_degrees();
        if o.peak_dps >= p.turn_min_peak_dps
            && (p.turn_min_s..=p.turn_max_s).contains(&duration)
            && angle.abs() >= p.turn_min_angle_deg
        {
            self.turn_index += 1;
            self.counters.turns += 1;
            out.push(Detection::Turn(Turn {
                index: self.turn_index,
                start_s: o.start_s,
                end_s: o.last_s,
                angle_deg: angle,
                peak_rate_dps: o.peak_dps,
            }));
        }
    }
}
