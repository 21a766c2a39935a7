//! The shape every streaming algorithm of the lab has: inputs in, outputs out, nothing else.
//!
//! An operator owns no socket, file or clock: time comes only from its inputs' stamps. The same
//! operator runs inside its node (the runtime feeds it from the bus), chained in process by
//! `gait analyze`, and in tests, so live and offline results are the same.

/// A streaming algorithm.
pub trait Operator {
    type Input;
    type Output;

    /// Takes one input and appends to `out` whatever it can now decide.
    fn push(&mut self, input: Self::Input, out: &mut Vec<Self::Output>);

    /// The input has ended: appends to `out` everything still held.
    fn finish(&mut self, out: &mut Vec<Self::Output>);
}
