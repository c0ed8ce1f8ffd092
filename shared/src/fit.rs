//! Least-squares line fit (Campbell's speed-crush line V = b0 + b1·C for
//! the crash tests and the lab).

/// `y = b0 + b1 x` with its coefficient of determination.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    /// Intercept.
    pub b0: f64,
    /// Slope.
    pub b1: f64,
    /// R².
    pub r2: f64,
}

/// Fits a line through `(x, y)` pairs; `None` with fewer than two distinct x.
pub fn line(points: &[(f64, f64)]) -> Option<LineFit> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = points.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let b1 = sxy / sxx;
    let b0 = my - b1 * mx;
    let r2 = if syy > 0.0 {
        (sxy * sxy) / (sxx * syy)
    } else {
        1.0
    };
    Some(LineFit { b0, b1, r2 })
}
