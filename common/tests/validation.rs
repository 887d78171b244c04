//! Every refused parameter gives its typed error, naming the bad value.

use common::*;

fn params() -> DesignParams {
    DesignParams::paper_defaults(PlantParams::new(ModelKind::Inverted, 2.5, 0.1).unwrap())
}

fn err(p: DesignParams) -> DesignError {
    Design::new(p).unwrap_err()
}

#[test]
fn horizons_and_weight_are_checked() {
    let mut p = params();
    (p.np, p.nc) = (2, 3);
    assert_eq!(err(p), DesignError::NpLessThanNc { np: 2, nc: 3 });
    let mut p = params();
    p.nc = 0;
    assert_eq!(err(p), DesignError::NcZero);
    let mut p = params();
    p.r = -0.1;
    assert_eq!(err(p), DesignError::NegativeWeight(-0.1));
    let mut p = params();
    p.r = f64::NAN;
    assert!(matches!(err(p), DesignError::NonFinite { name: "r", .. }));
    // r = 0 is fine while ΦᵀΦ is regular ...
    let mut p = params();
    p.r = 0.0;
    assert!(Design::new(p).is_ok());
    // ... and refused when it is singular: Nc > Np is excluded, so force a zero column by a
    // plant whose input does not reach the output over a 1-step horizon (paper model, Np = 1,
    // Nc = 1 has Φ = [Cp Bp] ≠ 0), so build the singular case directly
    let phi = nalgebra::DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
    let f = nalgebra::DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
    let e = common::design::UnconstrainedGain::new(&phi, &f, 0.0).unwrap_err();
    assert_eq!(e, DesignError::SingularHessian(0.0));
    assert!(common::design::UnconstrainedGain::new(&phi, &f, 0.5).is_ok());
}

#[test]
fn plant_numbers_are_checked() {
    assert_eq!(
        PlantParams::new(ModelKind::Inverted, 2.5, 0.0).unwrap_err(),
        DesignError::NonPositivePeriod(0.0)
    );
    assert_eq!(
        PlantParams::new(ModelKind::Inverted, -1.0, 0.1).unwrap_err(),
        DesignError::NonPositiveOmega(-1.0)
    );
    assert!(matches!(
        PlantParams::new(ModelKind::Inverted, f64::INFINITY, 0.1).unwrap_err(),
        DesignError::NonFinite { name: "omega0", .. }
    ));
}

#[test]
fn limits_are_checked() {
    assert_eq!(
        Limits::new(1.0, 1.0, -0.1, 0.1).unwrap_err(),
        DesignError::TorqueLimits {
            umin: 1.0,
            umax: 1.0
        }
    );
    assert_eq!(
        Limits::new(-1.0, 1.0, 0.0, 0.1).unwrap_err(),
        DesignError::RateMin(0.0)
    );
    assert_eq!(
        Limits::new(-1.0, 1.0, -0.1, -0.2).unwrap_err(),
        DesignError::RateMax(-0.2)
    );
    assert_eq!(
        QpSettings::new(0, 1e-7).unwrap_err(),
        DesignError::QpMaxIter
    );
    assert_eq!(
        QpSettings::new(38, 0.0).unwrap_err(),
        DesignError::QpTol(0.0)
    );
}

#[test]
fn unstable_observer_is_refused_unless_allowed() {
    let mut p = params();
    p.observer = ObserverPoles::Naive10;
    let e = err(p.clone());
    let DesignError::UnstableObserverPole { modulus, .. } = e else {
        panic!("{e:?}")
    };
    assert!(modulus > 1.0);
    assert!(e.to_string().contains("outside the unit circle"), "{e}");
    p.allow_unstable_observer = true;
    assert!(Design::new(p).is_ok());
    let mut p = params();
    p.observer = ObserverPoles::parse("0.5,1.5").unwrap();
    assert!(matches!(err(p), DesignError::UnstableObserverPole { .. }));
}

#[test]
fn explicit_observer_poles_parse() {
    assert_eq!(
        ObserverPoles::parse("cont10").unwrap(),
        ObserverPoles::Cont10
    );
    let ObserverPoles::Explicit(p) = ObserverPoles::parse("0.3+0.2j,0.3-0.2j").unwrap() else {
        panic!()
    };
    assert_eq!((p[0].re, p[0].im, p[1].im), (0.3, 0.2, -0.2));
    let ObserverPoles::Explicit(p) = ObserverPoles::parse("0.1, -0.2").unwrap() else {
        panic!()
    };
    assert_eq!((p[0].re, p[1].re), (0.1, -0.2));
    for bad in ["0.3+0.2j,0.3+0.2j", "0.5", "a,b", "0.1,0.2,0.3"] {
        let e = ObserverPoles::parse(bad).unwrap_err();
        assert!(e.to_string().contains(bad), "{bad}: {e}");
    }
    // an explicit pair is placed where asked
    let mut d = params();
    d.observer = ObserverPoles::parse("0.3+0.2j,0.3-0.2j").unwrap();
    let d = Design::new(d).unwrap();
    let mut ims: Vec<f64> = d.observer_poles.iter().map(|z| z.im).collect();
    ims.sort_by(f64::total_cmp);
    assert!((d.observer_poles[0].re - 0.3).abs() < 1e-9 && (ims[1] - 0.2).abs() < 1e-9);
}

#[test]
fn scenarios_are_checked() {
    assert!(Scenario::from_name("zigzag", None, None).is_none());
    let e = Scenario::from_name("sine", None, Some(0.0))
        .unwrap()
        .unwrap_err();
    assert!(e.to_string().contains('0'), "{e}");
    let s = Scenario::from_name("square", Some(1.0), Some(2.0))
        .unwrap()
        .unwrap();
    assert_eq!(
        (
            s.reference(0, 0.1),
            s.reference(10, 0.1),
            s.reference(20, 0.1)
        ),
        (1.0, -1.0, 1.0)
    );
}
