//! Sensor-to-body axis mappings such as `x=up,y=right,z=forward`.
//!
//! Body frame of the pelvis: x forward (anterior), y left, z up. Each sensor axis is said to
//! point along one body direction (`forward`, `back`, `left`, `right`, `up`, `down`, optionally
//! with a minus sign: `y=-left` = `y=right`). The mapping must be a rotation: a mirror image
//! (left-handed mapping) is refused, since it would swap left and right.
use std::fmt;
use std::str::FromStr;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AxesError {
    #[error("`{0}` is not AXIS=DIRECTION (e.g. x=up)")]
    Syntax(String),
    #[error("unknown sensor axis `{0}` (use x, y or z)")]
    Axis(String),
    #[error(
        "unknown direction `{0}` (use forward, back, left, right, up or down, optionally with -)"
    )]
    Direction(String),
    #[error("sensor axis {0} is given twice")]
    Repeated(char),
    #[error("sensor axes {0} are missing: give all three, e.g. x=up,y=right,z=forward")]
    Missing(String),
    #[error("two sensor axes point along the same body axis")]
    Degenerate,
    #[error("`{0}` is a mirror image, not a rotation (left-handed): check the sign of one axis")]
    Reflection(String),
}

/// A signed permutation: `body = matrix * sensor`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AxisMap {
    /// Row-major 3x3 matrix of -1/0/+1.
    pub matrix: [[i8; 3]; 3],
}

impl AxisMap {
    pub const IDENTITY: AxisMap = AxisMap {
        matrix: [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    };

    pub fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        let m = &self.matrix;
        let row = |r: &[i8; 3]| r[0] as f64 * v[0] + r[1] as f64 * v[1] + r[2] as f64 * v[2];
        [row(&m[0]), row(&m[1]), row(&m[2])]
    }

    fn determinant(&self) -> i32 {
        let m = self.matrix.map(|r| r.map(i32::from));
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    }
}

fn direction(word: &str) -> Result<(usize, i8), AxesError> {
    let (negate, name) = match word.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, word.strip_prefix('+').unwrap_or(word)),
    };
    let (axis, sign) = match name {
        "forward" | "anterior" => (0, 1),
        "back" | "backward" | "posterior" => (0, -1),
        "left" => (1, 1),
        "right" => (1, -1),
        "up" | "superior" => (2, 1),
        "down" | "inferior" => (2, -1),
        _ => return Err(AxesError::Direction(word.to_owned())),
    };
    Ok((axis, if negate { -sign } else { sign }))
}

impl FromStr for AxisMap {
    type Err = AxesError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut matrix = [[0i8; 3]; 3];
        let mut seen = [false; 3];
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (axis, dir) = part
                .split_once('=')
                .ok_or_else(|| AxesError::Syntax(part.to_owned()))?;
            let column = match axis.trim() {
                "x" | "X" => 0,
                "y" | "Y" => 1,
                "z" | "Z" => 2,
                other => return Err(AxesError::Axis(other.to_owned())),
            };
            if seen[column] {
                return Err(AxesError::Repeated(['x', 'y', 'z'][column]));
            }
            seen[column] = true;
            let (row, sign) = direction(&dir.trim().to_ascii_lowercase())?;
            matrix[row][column] = sign;
        }
        let missing: String = (0..3)
            .filter(|&i| !seen[i])
            .map(|i| ['x', 'y', 'z'][i])
            .collect();
        if !missing.is_empty() {
            return Err(AxesError::Missing(missing));
        }
        let map = AxisMap { matrix };
        match map.determinant() {
            1 => Ok(map),
            -1 => Err(AxesError::Reflection(s.to_owned())),
            _ => Err(AxesError::Degenerate),
        }
    }
}

impl fmt::Display for AxisMap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const NAMES: [[&str; 2]; 3] = [["forward", "back"], ["left", "right"], ["up", "down"]];
        let mut parts = Vec::new();
        for (column, axis) in ['x', 'y', 'z'].iter().enumerate() {
            for (row, names) in NAMES.iter().enumerate() {
                match self.matrix[row][column] {
                    1 => parts.push(format!("{axis}={}", names[0])),
                    -1 => parts.push(format!("{axis}={}", names[1])),
                    _ => {}
                }
            }
        }
        f.write_str(&parts.join(","))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mobgap_mounting() {
        // mobgap: x up, y right, z anterior; at rest acc_x = +9.81 -> body z = +9.81.
        let map: AxisMap = "x=up,y=right,z=forward".parse().unwrap();
        assert_eq!(map.apply([9.81, 0.0, 0.0]), [0.0, 0.0, 9.81]);
        assert_eq!(map.apply([0.0, 1.0, 0.0]), [0.0, -1.0, 0.0]);
        assert_eq!(map.apply([0.0, 0.0, 2.0]), [2.0, 0.0, 0.0]);
        assert_eq!(map.to_string(), "x=up,y=right,z=forward");
        assert_eq!("x=up,y=-left,z=forward".parse::<AxisMap>().unwrap(), map);
    }

    #[test]
    fn bad_mappings_are_explained() {
        assert_eq!(
            "x=forward,y=left".parse::<AxisMap>(),
            Err(AxesError::Missing("z".into()))
        );
        assert!(matches!(
            "x=forward,y=right,z=up".parse::<AxisMap>(),
            Err(AxesError::Reflection(_))
        ));
        assert_eq!(
            "x=up,y=up,z=forward".parse::<AxisMap>(),
            Err(AxesError::Degenerate)
        );
        assert!(matches!(
            "x=sideways,y=left,z=up".parse::<AxisMap>(),
            Err(AxesError::Direction(_))
        ));
        assert!(matches!(
            "x=up,x=left,z=up".parse::<AxisMap>(),
            Err(AxesError::Repeated('x'))
        ));
        assert_eq!(
            "x=forward,y=left,z=up".parse::<AxisMap>().unwrap(),
            AxisMap::IDENTITY
        );
    }
}
