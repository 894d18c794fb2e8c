//! Inertial parameters: the ten numbers per body that the dynamics is linear in.
//!
//! Layout per body (Pinocchio's `Inertia::toDynamicParameters`): `π = [m, m·cx, m·cy, m·cz,
//! Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`, the mass, the first moment `h = m·c` and the rotational
//! inertia `I` about the body frame's origin, in the body frame. A mechanism generated with
//! `#[cogdyn(inertial_parameters = runtime)]` keeps them in its field `inertial_parameters`.
//!
//! **Physical consistency** (Wensing, Kim & Slotine, 2017): `π` is the inertia of some mass
//! distribution exactly when the *pseudo-inertia*
//!
//! ```text
//! J(π) = [ Σ   h ]      Σ = ½ tr(I)·1 − I   (the second moment ∫ r rᵀ dm)
//!        [ hᵀ  m ]
//! ```
//!
//! is positive semidefinite. This implies `m ≥ 0`, `h = 0` when `m = 0`, and the triangle
//! inequalities of the principal moments about the COG. Least-squares identification does not
//! enforce it.

use nalgebra::{Matrix4, SymmetricEigen};

use crate::{DynamicsError, Real};

/// The pseudo-inertia `J(π)` of one body's ten parameters (see the [module](self) docs).
pub fn pseudo_inertia<T: Real>(pi: &[T; 10]) -> Matrix4<T> {
    let [m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz] = *pi;
    let half_tr = (ixx + iyy + izz) * T::lit(0.5);
    Matrix4::new(
        half_tr - ixx,
        -ixy,
        -ixz,
        hx,
        -ixy,
        half_tr - iyy,
        -iyz,
        hy,
        -ixz,
        -iyz,
        half_tr - izz,
        hz,
        hx,
        hy,
        hz,
        m,
    )
}

/// Checks parameters laid out ten per body: every entry finite, and each body's
/// pseudo-inertia positive semidefinite up to rounding (its smallest eigenvalue ≥ `−64 ε` times
/// its largest magnitude, after scaling the body's parameters by their largest magnitude). An
/// eigen-solve that does not converge in 1000 iterations counts as a failure. A trailing partial block (a length that is not a multiple of ten)
/// is reported as body `len / 10`.
///
/// # Errors
/// - [`DynamicsError::NonFinite`] naming `"inertial_parameters"` and the first bad entry;
/// - [`DynamicsError::NonPhysicalInertia`] with the index of the first body that fails.
pub fn check_parameters<T: Real>(pi: &[T]) -> Result<(), DynamicsError> {
    if let Some(index) = pi.iter().position(|x| !x.is_finite()) {
        return Err(DynamicsError::NonFinite {
            argument: "inertial_parameters",
            index,
        });
    }
    let mut blocks = pi.chunks_exact(10);
    for (link, block) in blocks.by_ref().enumerate() {
        let mut block: [T; 10] = block.try_into().unwrap_or([T::zero(); 10]);
        // The test is scale-invariant: divide by the largest entry first, so that `J` cannot
        // overflow (the eigen-solver would then never converge).
        let size = block.iter().fold(T::zero(), |a, &x| a.max(x.abs()));
        if size == T::zero() {
            continue; // a massless body with no inertia: physical
        }
        block.iter_mut().for_each(|x| *x /= size);
        // Bounded iterations: an input on which the solver does not converge is refused.
        let eig = SymmetricEigen::try_new(pseudo_inertia(&block), T::default_epsilon(), 1000)
            .ok_or(DynamicsError::NonPhysicalInertia { link })?
            .eigenvalues;
        let scale = eig.iter().fold(T::zero(), |a, &l| a.max(l.abs()));
        let lowest = eig.iter().fold(T::zero(), |a, &l| a.min(l));
        // A NaN eigenvalue (which the finite, scaled input should not give) fails too.
        let floor = -(T::default_epsilon() * T::lit(64.0) * scale);
        if lowest < floor || !lowest.is_finite() {
            return Err(DynamicsError::NonPhysicalInertia { link });
        }
    }
    if !blocks.remainder().is_empty() {
        return Err(DynamicsError::NonPhysicalInertia {
            link: pi.len() / 10,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A box of mass `m` and sides `a, b, c` centred at `c0`, about the frame origin.
    fn cuboid(m: f64, [a, b, c]: [f64; 3], c0: [f64; 3]) -> [f64; 10] {
        let ic = [b * b + c * c, a * a + c * c, a * a + b * b].map(|s| m * s / 12.0);
        let d2 = c0[0] * c0[0] + c0[1] * c0[1] + c0[2] * c0[2];
        let io = |r: usize, k: usize| {
            let diag = if r == k { ic[r] + m * d2 } else { 0.0 };
            diag - m * c0[r] * c0[k]
        };
        [
            m,
            m * c0[0],
            m * c0[1],
            m * c0[2],
            io(0, 0),
            io(0, 1),
            io(1, 1),
            io(0, 2),
            io(1, 2),
            io(2, 2),
        ]
    }

    #[test]
    fn the_pseudo_inertia_is_the_second_moment_of_point_masses() {
        // Two point masses: J = Σ m_k [r_k; 1][r_k; 1]ᵀ exactly.
        let pts = [(0.7, [0.3, -0.2, 0.5]), (1.9, [-0.1, 0.4, 0.25])];
        let mut pi = [0.0; 10];
        let mut expect = Matrix4::<f64>::zeros();
        for (m, r) in pts {
            let p = cuboid(m, [0.0; 3], r);
            pi.iter_mut().zip(p).for_each(|(a, b)| *a += b);
            let v = nalgebra::Vector4::new(r[0], r[1], r[2], 1.0);
            expect += v * v.transpose() * m;
        }
        let j = pseudo_inertia(&pi);
        assert!((j - expect).abs().max() < 1e-15, "{j} vs {expect}");
    }

    #[test]
    fn physical_parameters_pass_and_broken_ones_name_the_link() {
        let a = cuboid(2.0, [0.3, 0.1, 0.2], [0.1, 0.0, -0.3]);
        let b = cuboid(0.5, [0.05, 0.05, 0.4], [0.0, 0.2, 0.0]);
        let mut pi = [0.0; 20];
        pi[..10].copy_from_slice(&a);
        pi[10..].copy_from_slice(&b);
        assert_eq!(check_parameters(&pi), Ok(()));
        // A massless body with nothing else is physical.
        assert_eq!(check_parameters(&[0.0; 10]), Ok(()));
        // A point mass (a semidefinite J of rank 1) is physical.
        assert_eq!(
            check_parameters(&cuboid(1.0, [0.0; 3], [0.2, 0.1, 0.0])),
            Ok(())
        );
        // Negative mass.
        pi[10] = -0.5;
        assert_eq!(
            check_parameters(&pi),
            Err(DynamicsError::NonPhysicalInertia { link: 1 })
        );
        pi[10] = 0.5;
        // A first moment without mass.
        let mut massless = [0.0; 10];
        massless[2] = 0.1;
        assert_eq!(
            check_parameters(&massless),
            Err(DynamicsError::NonPhysicalInertia { link: 0 })
        );
        // Principal moments about the COG that break the triangle inequality (Izz > Ixx + Iyy).
        let mut flat = cuboid(1.0, [0.1, 0.1, 0.1], [0.0; 3]);
        flat[9] += 0.01;
        assert_eq!(
            check_parameters(&flat),
            Err(DynamicsError::NonPhysicalInertia { link: 0 })
        );
        pi[3] = f64::NAN;
        assert_eq!(
            check_parameters(&pi),
            Err(DynamicsError::NonFinite {
                argument: "inertial_parameters",
                index: 3
            })
        );
        // Huge but finite entries: scaled before the test, no overflow.
        let mut huge = cuboid(1.0, [0.1, 0.2, 0.3], [0.0, 0.1, 0.0]);
        huge.iter_mut().for_each(|x| *x *= 1e306);
        assert_eq!(check_parameters(&huge), Ok(()));
        huge[0] = -huge[0];
        assert_eq!(
            check_parameters(&huge),
            Err(DynamicsError::NonPhysicalInertia { link: 0 })
        );
        assert_eq!(
            check_parameters(&[1.0; 12][..]),
            Err(DynamicsError::NonPhysicalInertia { link: 0 })
        );
        let mut tail = [0.0; 12];
        tail[10..].copy_from_slice(&[1.0; 2]);
        assert_eq!(
            check_parameters(&tail),
            Err(DynamicsError::NonPhysicalInertia { link: 1 })
        );
    }
}
