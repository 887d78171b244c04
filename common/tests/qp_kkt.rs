//! Property tests of the Hildreth QP: on random feasible problems, the result satisfies the
//! constraints and the KKT conditions.

use common::{Hildreth, QpSettings};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

fn problem() -> impl Strategy<Value = (DMatrix<f64>, DVector<f64>, f64, f64, f64, usize)> {
    (1usize..=5).prop_flat_map(|n| {
        (
            proptest::collection::vec(-1.0f64..1.0, n * n),
            proptest::collection::vec(-20.0f64..20.0, n),
            0.1f64..5.0,  // amplitude limit around u_prev
            0.05f64..1.0, // rate limit
            -2.0f64..2.0, // u(k-1)
            Just(n),
        )
            .prop_map(|(q, f, amp, rate, uprev, n)| {
                let q = DMatrix::from_vec(n, n, q);
                let e = q.transpose() * &q + DMatrix::identity(n, n) * 0.5;
                (e, DVector::from_vec(f), amp, rate, uprev, n)
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]
    #[test]
    fn hildreth_result_is_feasible_and_satisfies_kkt((e, f, amp, rate, uprev, n) in problem()) {
        // the cgpc constraint shape: umin ≤ u_prev + cumsum(x) ≤ umax, |x_i| ≤ rate
        let (umin, umax) = (uprev - amp, uprev + amp);
        let mc = DMatrix::from_fn(4 * n, n, |i, j| {
            let (blk, row) = (i / n, i % n);
            let t = f64::from(u8::from(j <= row));
            let id = f64::from(u8::from(j == row));
            [t, -t, id, -id][blk]
        });
        let mut gam = DVector::zeros(4 * n);
        for i in 0..n {
            gam[i] = umax - uprev;
            gam[n + i] = -umin + uprev;
            gam[2 * n + i] = rate;
            gam[3 * n + i] = rate;
        }
        let mut q = Hildreth::new(&e, mc.clone(), QpSettings::new(100_000, 1e-24).unwrap()).unwrap();
        let mut x = DVector::zeros(n);
        let stats = q.solve(&f, &gam, &mut x);
        prop_assume!(!stats.limit_hit);
        let lambda = q.lambda().clone();
        let slack = &gam - &mc * &x;
        let scale = 1.0 + f.amax() + e.amax();
        // primal feasibility
        prop_assert!(slack.min() >= -1e-6 * scale, "violated by {}", -slack.min());
        // dual feasibility
        prop_assert!(lambda.min() >= 0.0);
        // stationarity: E x + f + Mcᵀ λ = 0
        let grad = &e * &x + &f + mc.transpose() * &lambda;
        prop_assert!(grad.amax() <= 1e-6 * scale, "stationarity residual {}", grad.amax());
        // complementary slackness
        for i in 0..lambda.len() {
            prop_assert!((lambda[i] * slack[i]).abs() <= 1e-6 * scale, "λ{i}·s{i} = {}", lambda[i] * slack[i]);
        }
    }
}
