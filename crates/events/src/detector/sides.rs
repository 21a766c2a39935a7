//! Sides by the alternation of the feet: each contact's own evidence (its band-passed yaw
//! rate) is one vote among its neighbours', those of the other parity counting for the other
//! side, each weighted by its size; a pause that may hide a missed contact breaks the chain.
use gait_model::{EventKind, GaitEvent, Side};

use super::{Detection, EventDetector, HeldContact, LastContact, side_of};

impl EventDetector {
    pub(super) fn initial_contact(
        &mut self,
        t_s: f64,
        yaw_band: f64,
        step_period_s: f64,
        now: f64,
        out: &mut Vec<Detection>,
    ) {
        let mut fc = None;
        let same_chain = match self.last_ic {
            Some(last) if t_s - last.t_s <= self.p.max_break_s => {
                let best = self
                    .fc_candidates
                    .iter()
                    .filter(|(t, _)| *t > last.t_s && *t < t_s)
                    .copied()
                    .max_by(|x, y| x.1.total_cmp(&y.1));
                if let Some((t_fc, _)) = best {
                    self.event_index += 1;
                    self.counters.final_contacts += 1;
                    fc = Some(GaitEvent {
                        t_s: t_fc,
                        kind: EventKind::FinalContact,
                        side: Side::Unknown,
                        bout: self.bout,
                        index: self.event_index,
                        step_period_s,
                        decided_at_s: now,
                        side_confidence: 0.0,
                    });
                }
                t_s - last.t_s <= self.p.side_chain_steps * step_period_s
            }
            Some(_) => {
                self.bout += 1;
                false
            }
            None => false,
        };
        if !same_chain {
            self.release(true, now, out);
        }
        self.fc_candidates.retain(|(t, _)| *t > t_s);
        self.event_index += 1;
        self.counters.initial_contacts += 1;
        self.last_ic = Some(LastContact { t_s, step_period_s });
        self.chain.push_back(HeldContact {
            ic: GaitEvent {
                t_s,
                kind: EventKind::InitialContact,
                side: side_of(yaw_band),
                bout: self.bout,
                index: self.event_index,
                step_period_s,
                decided_at_s: now,
                side_confidence: 0.0,
            },
            fc,
            yaw_band,
            released: false,
        });
        self.release(false, now, out);
    }

    /// Publishes the held contacts whose vote is complete (all of them when the chain is
    /// `closed`), each after the final contact before it.
    pub(super) fn release(&mut self, closed: bool, now: f64, out: &mut Vec<Detection>) {
        let (k, ahead) = (self.p.side_vote_contacts, self.vote_ahead);
        let n = self.chain.len();
        for i in 0..n {
            if self.chain[i].released {
                continue;
            }
            if !closed && i + ahead >= n {
                break;
            }
            // Contacts of the same parity vote for their side, the others for the opposite one,
            // each with the weight of its evidence.
            let (vote, weight) = (i.saturating_sub(k)..(i + ahead + 1).min(n))
                .map(|j| {
                    let b = self.chain[j].yaw_band;
                    if (i + j) % 2 == 0 { b } else { -b }
                })
                .fold((0.0, 0.0), |(v, w), b| (v + b, w + b.abs()));
            let h = &mut self.chain[i];
            h.released = true;
            let side = side_of(vote);
            let confidence = if side == Side::Unknown {
                0.0
            } else {
                0.5 + 0.5 * vote.abs() / weight
            };
            if side != h.ic.side {
                self.counters.sides_outvoted += 1;
            }
            if let Some(mut fc) = h.fc {
                // After a contact of one foot, the other foot leaves the ground.
                fc.side = self.last_side.map_or(Side::Unknown, Side::opposite);
                fc.side_confidence = if fc.side == Side::Unknown {
                    0.0
                } else {
                    self.last_side_confidence
                };
                fc.decided_at_s = now;
                out.push(Detection::Event(fc));
            }
            h.ic.side = side;
            h.ic.side_confidence = confidence;
            h.ic.decided_at_s = now;
            out.push(Detection::Event(h.ic));
            self.last_side = Some(side);
            self.last_side_confidence = confidence;
        }
        if closed {
            self.chain.clear();
        }
        // Released contacts vote only on the k after them.
        while self.chain.len() > k && self.chain.iter().take(k + 1).all(|h| h.released) {
            self.chain.pop_front();
        }
    }
}
