//! The log header's `gains=`: the hash of K alone for the seed's law, and
//! for any other law K followed by each balancing option behind its tag —
//! every option, and every constant in one, changes it.

use std::collections::HashSet;

use controllers::catch::CatchGains;
use controllers::compensation::{DeadBandFeedForward, IntegralAction};
use controllers::firmware::GainsHash;
use controllers::observer::ObserverGains;
use controllers::{Arithmetic, BalanceOptions};

const K: [f32; 4] = [45.895_59, 9.523_149, -29.947_52, -16.713_71];

fn observer() -> ObserverGains {
    // Distinct values, so that two slots swapped would also show.
    let v = |i: usize| 0.01 + i as f32 * 0.125;
    ObserverGains {
        phi: core::array::from_fn(|r| core::array::from_fn(|c| v(r * 3 + c))),
        gamma_new: core::array::from_fn(|r| v(20 + r)),
        gamma_old: core::array::from_fn(|r| v(30 + r)),
        correction: core::array::from_fn(|r| core::array::from_fn(|c| v(40 + r * 2 + c))),
        force_per_duty_n: 0.063,
        force_per_m_s: -0.41,
    }
}

const INTEGRAL: IntegralAction = IntegralAction { k_i: -17.3, period_s: 0.002, z_limit_m_s: 0.029 };
const DEAD_BAND: DeadBandFeedForward = DeadBandFeedForward { offset_n: 0.102, coulomb_n: 0.070, per_band_n: 10.0 };
const CATCH: CatchGains = CatchGains { k: [9.357_766, 2.052_376, -0.968_795, -1.568_842], hold_us: 1_000_000, ramp_us: 2_000_000 };

fn everything() -> BalanceOptions {
    BalanceOptions { observer: Some(observer()), integral: Some(INTEGRAL), dead_band: Some(DEAD_BAND), arithmetic: Arithmetic::Float, catch: Some(CATCH) }
}

/// FNV-1a 32 over `bytes`, written out from its definition.
fn fnv1a(bytes: &[u8]) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for &b in bytes {
        h = (h ^ b as u32).wrapping_mul(16_777_619);
    }
    h
}

fn le(vs: &[f32]) -> Vec<u8> {
    vs.iter().flat_map(|v| v.to_bits().to_le_bytes()).collect()
}

#[test]
fn the_seed_law_keeps_the_hash_of_k_alone() {
    assert_eq!(GainsHash::of_law(&K, &BalanceOptions::NONE), GainsHash::of(&K));
    assert_eq!(GainsHash::of(&K), GainsHash(fnv1a(&le(&K))));
}

#[test]
fn an_option_follows_k_behind_its_tag() {
    let mut bytes = le(&K);
    bytes.push(b'I');
    bytes.extend(le(&[INTEGRAL.k_i, INTEGRAL.period_s, INTEGRAL.z_limit_m_s]));
    let integral = BalanceOptions { integral: Some(INTEGRAL), ..BalanceOptions::NONE };
    assert_eq!(GainsHash::of_law(&K, &integral), GainsHash(fnv1a(&bytes)));
    // The integer arithmetic is a tag alone: its folded gains follow from K
    // and the rig, which the header names by its fingerprint.
    let mut bytes = le(&K);
    bytes.push(b'Z');
    let integer = BalanceOptions { arithmetic: Arithmetic::Integer, ..BalanceOptions::NONE };
    assert_eq!(GainsHash::of_law(&K, &integer), GainsHash(fnv1a(&bytes)));
}

#[test]
fn every_option_and_every_constant_in_one_changes_the_hash() {
    let mut variants: Vec<(String, BalanceOptions)> = vec![
        ("none".into(), BalanceOptions::NONE),
        ("everything".into(), everything()),
        ("integer".into(), BalanceOptions { arithmetic: Arithmetic::Integer, ..BalanceOptions::NONE }),
        ("observer".into(), BalanceOptions { observer: Some(observer()), ..BalanceOptions::NONE }),
        ("integral".into(), BalanceOptions { integral: Some(INTEGRAL), ..BalanceOptions::NONE }),
        ("dead band".into(), BalanceOptions { dead_band: Some(DEAD_BAND), ..BalanceOptions::NONE }),
        ("catch".into(), BalanceOptions { catch: Some(CATCH), ..BalanceOptions::NONE }),
        // The same three numbers as the integral's, as a dead band: the tag tells them apart.
        (
            "dead band with the integral's numbers".into(),
            BalanceOptions {
                dead_band: Some(DeadBandFeedForward { offset_n: INTEGRAL.k_i, coulomb_n: INTEGRAL.period_s, per_band_n: INTEGRAL.z_limit_m_s }),
                ..BalanceOptions::NONE
            },
        ),
    ];
    // One bit of one constant, for each constant of each option.
    let flip = |v: &mut f32| *v = f32::from_bits(v.to_bits() ^ 1);
    let mut one_flipped = |name: String, change: &dyn Fn(&mut BalanceOptions)| {
        let mut o = everything();
        change(&mut o);
        variants.push((name, o));
    };
    for r in 0..4 {
        for c in 0..3 {
            one_flipped(format!("phi[{r}][{c}]"), &|o| flip(&mut o.observer.as_mut().unwrap().phi[r][c]));
        }
        one_flipped(format!("gamma_new[{r}]"), &|o| flip(&mut o.observer.as_mut().unwrap().gamma_new[r]));
        one_flipped(format!("gamma_old[{r}]"), &|o| flip(&mut o.observer.as_mut().unwrap().gamma_old[r]));
    }
    for r in 0..5 {
        for c in 0..2 {
            one_flipped(format!("correction[{r}][{c}]"), &|o| flip(&mut o.observer.as_mut().unwrap().correction[r][c]));
        }
    }
    one_flipped("force_per_duty_n".into(), &|o| flip(&mut o.observer.as_mut().unwrap().force_per_duty_n));
    one_flipped("force_per_m_s".into(), &|o| flip(&mut o.observer.as_mut().unwrap().force_per_m_s));
    one_flipped("k_i".into(), &|o| flip(&mut o.integral.as_mut().unwrap().k_i));
    one_flipped("period_s".into(), &|o| flip(&mut o.integral.as_mut().unwrap().period_s));
    one_flipped("z_limit_m_s".into(), &|o| flip(&mut o.integral.as_mut().unwrap().z_limit_m_s));
    one_flipped("offset_n".into(), &|o| flip(&mut o.dead_band.as_mut().unwrap().offset_n));
    one_flipped("coulomb_n".into(), &|o| flip(&mut o.dead_band.as_mut().unwrap().coulomb_n));
    one_flipped("per_band_n".into(), &|o| flip(&mut o.dead_band.as_mut().unwrap().per_band_n));
    one_flipped("integer".into(), &|o| o.arithmetic = Arithmetic::Integer);
    for j in 0..4 {
        one_flipped(format!("catch k[{j}]"), &|o| flip(&mut o.catch.as_mut().unwrap().k[j]));
    }
    one_flipped("hold_us".into(), &|o| o.catch.as_mut().unwrap().hold_us ^= 1);
    one_flipped("ramp_us".into(), &|o| o.catch.as_mut().unwrap().ramp_us ^= 1);
    // 8 named laws, 32 observer constants, 3 + 3 others, the arithmetic, 6 of the catch.
    assert_eq!(variants.len(), 8 + 32 + 6 + 1 + 6);
    let mut seen = HashSet::new();
    for (name, o) in &variants {
        let h = GainsHash::of_law(&K, o);
        assert!(seen.insert(h), "{name}: hash {h} already given by another law");
    }
}
