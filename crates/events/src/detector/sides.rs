//! Sides by the alternation of the feet: each contact's own evidence (the trunk's sway towards
//! the foot that lands, [`SideCues`]) is one vote among its neighbours', those of the other
//! parity counting for the other side, each weighted by its size; a pause that may hide a
//! missed contact breaks the chain.
use gait_model::{EventKind, GaitEvent, Side};

use super::{Detection, EventDetector, FoundContact, HeldContact, LastContact, side_of};

impl EventDetector {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn initial_contact(
        &mut self,
        t_s: f64,
        impact_s: f64,
        cues: SideEvidence,
        step_period_s: f64,
        prominence: f64,
        now: f64,
        out: &mut Vec<Detection>,
    ) {
        let (starts_bout, fc_t_s) = match self.last_ic {
            Some(last) if t_s - last.t_s <= self.p.max_break_s => {
                let best = self
                    .fc_candidates
                    .iter()
                    .filter(|(t, _)| *t > last.t_s && *t < t_s)
                    .copied()
                    .max_by(|x, y| x.1.total_cmp(&y.1));
                (false, best.map(|(t, _)| t))
            }
            Some(_) => {
                self.bout += 1;
                (true, None)
            }
            None => (true, None),
        };
        self.fc_candidates.retain(|(t, _)| *t > t_s);
        let bout_contacts = match self.last_ic {
            Some(last) if !starts_bout => last.bout_contacts + 1,
            _ => 1,
        };
        self.last_ic = Some(LastContact {
            t_s,
            step_period_s,
            prominence,
            bout_contacts,
            up: cues.up,
        });
        let found = FoundContact {
            t_s,
            impact_s,
            cues,
            step_period_s,
            prominence,
            fc_t_s,
            bout: self.bout,
            starts_bout,
        };
        if starts_bout {
            // The bout before is over: its opening and its chain are decided now.
            self.open_bout(true, now, out);
            self.release(true, now, out);
        }
        if self.p.initiation_ratio > 0.0 && (starts_bout || !self.opening.is_empty()) {
            self.opening.push(found);
            self.open_bout(false, now, out);
        } else {
            self.chain_contact(found, now, out);
        }
    }

    /// Tests a bout's first contact against the `initiation_steps` after it (with those there
    /// are once the bout is `complete`): a weight shift is dropped and the next contact tested
    /// in turn; the first step and everything held behind it go on to the side vote.
    pub(super) fn open_bout(&mut self, complete: bool, now: f64, out: &mut Vec<Detection>) {
        let m = self.p.initiation_steps.max(1);
        while !self.opening.is_empty() {
            let n = self.opening.len();
            if n <= m && !complete {
                return;
            }
            let mut next: Vec<f64> = self.opening[1..n.min(m + 1)]
                .iter()
                .map(|c| c.prominence)
                .collect();
            next.sort_by(f64::total_cmp);
            let median = match next.len() {
                0 => f64::NAN,
                k if k % 2 == 1 => next[k / 2],
                k => 0.5 * (next[k / 2 - 1] + next[k / 2]),
            };
            if self.opening[0].prominence < self.p.initiation_ratio * median {
                self.opening.remove(0);
                self.opening[0].starts_bout = true;
                self.counters.initiation_dropped += 1;
                continue;
            }
            let mut opening = std::mem::take(&mut self.opening);
            for found in opening.drain(..) {
                self.chain_contact(found, now, out);
            }
            self.opening = opening;
        }
    }

    /// A contact into the side vote: it joins the chain of the contacts before it unless a
    /// pause that may hide a missed contact lies between them.
    fn chain_contact(&mut self, c: FoundContact, now: f64, out: &mut Vec<Detection>) {
        let same_chain = !c.starts_bout
            && self
                .last_chained_s
                .is_some_and(|last| c.t_s - last <= self.p.side_chain_steps * c.step_period_s);
        if !same_chain {
            self.release(true, now, out);
        }
        self.last_chained_s = Some(c.t_s);
        let fc = c.fc_t_s.map(|t_fc| {
            self.event_index += 1;
            self.counters.final_contacts += 1;
            GaitEvent {
                t_s: t_fc,
                kind: EventKind::FinalContact,
                side: Side::Unknown,
                bout: c.bout,
                index: self.event_index,
                step_period_s: c.step_period_s,
                decided_at_s: now,
                side_confidence: 0.0,
                boundary_s: t_fc,
            }
        });
        self.event_index += 1;
        self.counters.initial_contacts += 1;
        self.sides.learn(&c.cues);
        self.chain.push_back(HeldContact {
            ic: GaitEvent {
                t_s: c.impact_s,
                boundary_s: c.t_s,
                kind: EventKind::InitialContact,
                side: side_of(self.sides.evidence(c.cues.sway)),
                bout: c.bout,
                index: self.event_index,
                step_period_s: c.step_period_s,
                decided_at_s: now,
                side_confidence: 0.0,
            },
            fc,
            // A bout's first contact has a final contact before it only when a weight shift
            // before it was dropped: the foot that lands is the one that left.
            fc_own_side: c.starts_bout,
            sway: c.cues.sway,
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
                    let h = &self.chain[j];
                    let b = self.sides.evidence(h.sway);
                    if (i + j) % 2 == 0 { b } else { -b }
                })
                .fold((0.0, 0.0), |(v, w), b| (v + b, w + b.abs()));
            let side = side_of(vote);
            if side != Side::Unknown && self.sides.against_yaw_rule() {
                self.counters.sides_against_yaw_rule += 1;
            }
            let h = &mut self.chain[i];
            h.released = true;
            let confidence = if side == Side::Unknown {
                0.0
            } else {
                self.sides.confidence(0.5 + 0.5 * vote.abs() / weight)
            };
            if side != h.ic.side {
                self.counters.sides_outvoted += 1;
            }
            if let Some(mut fc) = h.fc {
                // After a contact of one foot, the other foot leaves the ground.
                (fc.side, fc.side_confidence) = if h.fc_own_side {
                    (side, confidence)
                } else {
                    (
                        self.last_side.map_or(Side::Unknown, Side::opposite),
                        self.last_side_confidence,
                    )
                };
                if fc.side == Side::Unknown {
                    fc.side_confidence = 0.0;
                }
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

/// The share of people whose pelvis yaws McCamley's way (right contact: yaw band > 0): 16 of
/// 19 healthy adults in the independent check of issue 22 (in the other three the yaw rule
/// gave 0–39 % of sides right). A prior, not fitted here.
pub(super) const YAW_SIGN_HOLDS: f64 = 0.85;
/// The prior that `--axes` (or a recording's body frame) says the mounting right.
const AXES_RIGHT: f64 = 0.95;
/// The prior that a person's walk exchanges forward speed for height as an inverted pendulum
/// does (slowest at the top of the step: Cavagna 1976): true of walking in general, and of
/// every trial of mobgap-lab and ipol-patients (10 of 10, 5 people, a patient at EDSS 7 among
/// them); a prior, not fitted.
const PENDULUM_HOLDS: f64 = 0.95;

/// How the session's one sign of the sides (which way is right) stands: the share of contacts
/// whose yaw band agrees with the sway's side as the yaw rule (or the axes) reads it, the
/// pendulum's z for that reading (> 0 agrees), how sure the sign taken is, and whether it is
/// against the yaw rule's (or the axes') reading.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct SideSign {
    pub yaw_rule_agreement: Option<f64>,
    pub pendulum_z: f64,
    pub right_certainty: f64,
    pub against_yaw_rule: bool,
}

/// What a contact says about its side: McCamley's yaw band, the trunk's sway velocity and,
/// over the step before it, the pendulum's product of horizontal acceleration and vertical
/// velocity (all in the sensor's axes), with the vertical there.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SideEvidence {
    pub yaw_band: f64,
    pub sway: [f64; 3],
    pub pendulum: [f64; 3],
    pub up: [f64; 3],
}

/// The side of a contact from the trunk's sway: its velocity at the contact points to the foot
/// that lands (the centre of mass moves over the new stance foot), along a direction fixed to
/// the body. With body axes that direction is the body's right; otherwise its axis is learned
/// over the session as the sway that comes with McCamley's yaw-rate sign. Which way along it
/// is right — the session's one sign — is then weighed from two cues of different physics: the
/// yaw rule (it holds for most people, not all) and the inverted pendulum (walking is slowest
/// at the top of each step, so the horizontal acceleration against the vertical velocity points
/// backwards; backwards and up give the right). The confidence says how sure that sign is.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct SideCues {
    /// Which way the sway velocity points when the right foot lands (by the yaw rule), in the
    /// sensor's axes.
    sway_right: [f64; 3],
    body_axes: bool,
    /// Contacts with both cues, and those whose yaw-rate sign says the sway's side.
    contacts: f64,
    yaw_agrees: f64,
    /// The pendulum's products summed over the steps, their second moments (xx, xy, xz, yy,
    /// yz, zz: the spread of one step's) and the vertical summed at the contacts.
    pendulum: [f64; 3],
    pendulum_moments: [f64; 6],
    up: [f64; 3],
}

impl SideCues {
    /// The input is in body axes (x forward, y left, z up): right is −y.
    pub fn use_body_axes(&mut self) {
        self.body_axes = true;
        self.sway_right = [0.0, -1.0, 0.0];
    }

    /// The sway along the direction the yaw rule (or the axes) calls right.
    fn along(&self, sway: [f64; 3]) -> f64 {
        let n = norm(self.sway_right);
        if n > 0.0 {
            dot(sway, self.sway_right) / n
        } else {
            0.0
        }
    }

    /// The sway towards the right foot: > 0 for right (0 until a direction is known).
    pub fn evidence(&self, sway: [f64; 3]) -> f64 {
        let along = self.along(sway);
        if self.against_yaw_rule() {
            -along
        } else {
            along
        }
    }

    /// A contact found: its cues join the session's.
    pub fn learn(&mut self, c: &SideEvidence) {
        if !self.body_axes {
            let sign = c.yaw_band.signum();
            for (w, v) in self.sway_right.iter_mut().zip(c.sway) {
                *w += sign * v;
            }
        }
        let along = self.along(c.sway);
        if along != 0.0 && c.yaw_band != 0.0 {
            self.contacts += 1.0;
            if along.signum() == c.yaw_band.signum() {
                self.yaw_agrees += 1.0;
            }
        }
        let p = c.pendulum;
        self.pendulum = [0, 1, 2].map(|k| self.pendulum[k] + p[k]);
        self.up = [0, 1, 2].map(|k| self.up[k] + c.up[k]);
        let m = [
            p[0] * p[0],
            p[0] * p[1],
            p[0] * p[2],
            p[1] * p[1],
            p[1] * p[2],
            p[2] * p[2],
        ];
        for (s, m) in self.pendulum_moments.iter_mut().zip(m) {
            *s += m;
        }
    }

    /// How many standard errors the steps' pendulum products point backwards of the forward
    /// that the sway's right implies (up × right): > 0 says that right is right, < 0 that it
    /// is left; 0 without steps.
    pub fn pendulum_z(&self) -> f64 {
        let forward = cross(self.up, self.sway_right);
        let n = norm(forward);
        if n == 0.0 {
            return 0.0;
        }
        let f = forward.map(|v| v / n);
        let m = &self.pendulum_moments;
        let spread = f[0] * f[0] * m[0]
            + 2.0 * f[0] * f[1] * m[1]
            + 2.0 * f[0] * f[2] * m[2]
            + f[1] * f[1] * m[3]
            + 2.0 * f[1] * f[2] * m[4]
            + f[2] * f[2] * m[5];
        if spread > 0.0 {
            -dot(self.pendulum, f) / spread.sqrt()
        } else {
            0.0
        }
    }

    /// The probability that the direction the yaw rule (or the axes) calls right is right.
    fn sign_right(&self) -> f64 {
        // How surely the contacts so far say that the yaw rate agrees with the sway (a
        // logistic approximation of the normal's tail).
        let n = self.contacts;
        let z = if n > 0.0 {
            (2.0 * self.yaw_agrees - n) / n.sqrt()
        } else {
            0.0
        };
        let agrees = logistic(z);
        let prior = if self.body_axes {
            // Bayes over "the axes are right" and "the yaw rule holds for this person".
            let (a, y) = (AXES_RIGHT, YAW_SIGN_HOLDS);
            let if_agree = a * y / (a * y + (1.0 - a) * (1.0 - y));
            let if_not = a * (1.0 - y) / (a * (1.0 - y) + (1.0 - a) * y);
            agrees * if_agree + (1.0 - agrees) * if_not
        } else {
            YAW_SIGN_HOLDS * agrees + (1.0 - YAW_SIGN_HOLDS) * (1.0 - agrees)
        };
        // The pendulum's evidence, as sure as the steps say and the pendulum holds.
        let says = logistic(self.pendulum_z());
        let pendulum = PENDULUM_HOLDS * says + (1.0 - PENDULUM_HOLDS) * (1.0 - says);
        let odds = prior / (1.0 - prior) * pendulum / (1.0 - pendulum);
        odds / (1.0 + odds)
    }

    /// How the session's sign stands.
    pub fn sign(&self) -> SideSign {
        let p = self.sign_right();
        SideSign {
            yaw_rule_agreement: (self.contacts > 0.0).then(|| self.yaw_agrees / self.contacts),
            pendulum_z: self.pendulum_z(),
            right_certainty: p.max(1.0 - p),
            against_yaw_rule: p < 0.5,
        }
    }

    /// The session's sign is against the yaw rule's (or the axes') right.
    pub fn against_yaw_rule(&self) -> bool {
        self.sign_right() < 0.5
    }

    /// A contact's confidence from its vote's share (`local`: the probability that it is the
    /// foot the session's sign calls right) and how sure the session's sign is.
    pub fn confidence(&self, local: f64) -> f64 {
        let p = self.sign_right();
        let sign = p.max(1.0 - p);
        local * sign + (1.0 - local) * (1.0 - sign)
    }
}

/// A logistic approximation of the standard normal's distribution function.
fn logistic(z: f64) -> f64 {
    1.0 / (1.0 + (-1.7 * z).exp())
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(v: [f64; 3]) -> f64 {
    dot(v, v).sqrt()
}
