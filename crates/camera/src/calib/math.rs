//! The few 3x3 operations calibration needs; small enough not to need a linear-algebra
//! crate.

/// A 3x3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];
/// A 3x4 projection matrix, row-major.
pub type Mat34 = [[f64; 4]; 3];
/// A 3-vector.
pub type Vec3 = [f64; 3];

pub(crate) fn mul3(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

pub(crate) fn mul3v(a: &Mat3, v: &Vec3) -> Vec3 {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

pub(crate) fn transpose(a: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[j][i];
        }
    }
    m
}

pub(crate) fn det3(a: &Mat3) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

/// The inverse, or `None` for a (numerically) singular matrix.
pub(crate) fn inverse3(a: &Mat3) -> Option<Mat3> {
    let d = det3(a);
    let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    if !d.is_finite() || d.abs() <= 1e-12 * scale.powi(3) {
        return None;
    }
    let c = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0]
    };
    // The adjugate is the transposed cofactor matrix.
    Some([0, 1, 2].map(|j| [0, 1, 2].map(|i| c(i, j) / d)))
}

pub(crate) fn cross3(a: &Vec3, b: &Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(crate) fn norm3(a: &Vec3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

pub(crate) fn scale3(a: &Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Rotation vector (axis times angle) to matrix.
pub(crate) fn rodrigues_to_matrix(r: &Vec3) -> Mat3 {
    let theta = norm3(r);
    if theta < 1e-15 {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let k = scale3(r, 1.0 / theta);
    let (s, c) = theta.sin_cos();
    let v = 1.0 - c;
    [
        [
            c + k[0] * k[0] * v,
            k[0] * k[1] * v - k[2] * s,
            k[0] * k[2] * v + k[1] * s,
        ],
        [
            k[1] * k[0] * v + k[2] * s,
            c + k[1] * k[1] * v,
            k[1] * k[2] * v - k[0] * s,
        ],
        [
            k[2] * k[0] * v - k[1] * s,
            k[2] * k[1] * v + k[0] * s,
            c + k[2] * k[2] * v,
        ],
    ]
}

/// Rotation matrix to rotation vector, with the angle in `[0, pi]`.
pub(crate) fn rodrigues_from_matrix(m: &Mat3) -> Vec3 {
    let trace = m[0][0] + m[1][1] + m[2][2];
    let axis_sin = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]];
    // atan2 keeps the angle accurate near 0 and pi, where acos of the trace is not.
    let theta = (norm3(&axis_sin) / 2.0).atan2((trace - 1.0) / 2.0);
    if theta < 1e-8 {
        // Near identity: r ~ the antisymmetric part.
        return scale3(&axis_sin, 0.5);
    }
    if std::f64::consts::PI - theta > 1e-6 {
        return scale3(&axis_sin, theta / (2.0 * theta.sin()));
    }
    // Near a half turn: the axis from the symmetric part, (R + I) / 2 = k k'. Take the
    // largest component as positive and the others' signs from the off-diagonal terms.
    let sym = |i: usize, j: usize| (m[i][j] + m[j][i]) / 2.0;
    let diag = [0, 1, 2].map(|i| ((m[i][i] + 1.0) / 2.0).max(0.0));
    let big = (0..3).fold(0, |b, i| if diag[i] > diag[b] { i } else { b });
    let kb = diag[big].sqrt();
    let mut k = [0.0; 3];
    for (i, ki) in k.iter_mut().enumerate() {
        // (R + R')/2 + I = 2 k k' at a half turn, so sym(i, big) = 2 k_i k_big (i != big).
        *ki = if i == big {
            kb
        } else {
            sym(i, big) / (2.0 * kb)
        };
    }
    let n = norm3(&k);
    scale3(&k, theta / n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Mat3, b: &Mat3, tol: f64) -> bool {
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(x, y)| (x - y).abs() < tol)
    }

    #[test]
    fn rodrigues_round_trips_small_large_and_half_turns() {
        for r in [
            [0.0, 0.0, 0.0],
            [1e-10, 0.0, 0.0],
            [0.01, -0.02, 0.005],
            [0.5, 1.0, -0.3],
            [std::f64::consts::PI, 0.0, 0.0],
            [
                0.0,
                std::f64::consts::PI / 2f64.sqrt(),
                std::f64::consts::PI / 2f64.sqrt(),
            ],
        ] {
            let m = rodrigues_to_matrix(&r);
            assert!((det3(&m) - 1.0).abs() < 1e-12);
            let back = rodrigues_to_matrix(&rodrigues_from_matrix(&m));
            assert!(close(&m, &back, 1e-9), "{r:?}");
        }
    }

    #[test]
    fn inverse_inverts_and_refuses_singular() {
        let a = [[2.0, 1.0, 0.0], [0.0, 3.0, 1.0], [1.0, 0.0, 4.0]];
        let i = inverse3(&a).unwrap();
        assert!(close(
            &mul3(&a, &i),
            &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            1e-12
        ));
        assert!(inverse3(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]).is_none());
    }
}
