//! The imucal example session for tests: raw counts at 204.8 Hz, labelled parts
//! (`x_a`, `x_p`, … static faces; `x_rot`, … 360° turns). In CI `shared/` is beside the repository.

pub struct ImucalSession {
    pub acc: Vec<[f64; 3]>,
    pub gyr: Vec<[f64; 3]>,
    /// (label, first sample, end) of each part, in file order.
    pub parts: Vec<(String, usize, usize)>,
}

/// `None` (with a SKIPPED line) when the shared data are not there; a failure in CI
/// (`GAIT_REQUIRE_ALL`), where they must be.
pub fn imucal_session() -> Option<ImucalSession> {
    let path = gait_testdata::shared_data("imucal-example/annotated_session.csv")?;
    let text = std::fs::read_to_string(&path).expect("the imucal session reads");
    let mut s = ImucalSession {
        acc: vec![],
        gyr: vec![],
        parts: vec![],
    };
    for (i, line) in text.lines().skip(1).enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let v: Vec<f64> = f[2..8].iter().map(|x| x.parse().expect("number")).collect();
        s.acc.push([v[0], v[1], v[2]]);
        s.gyr.push([v[3], v[4], v[5]]);
        match s.parts.last_mut() {
            Some(p) if p.0 == f[0] => p.2 = i + 1,
            _ => s.parts.push((f[0].to_owned(), i, i + 1)),
        }
    }
    Some(s)
}
