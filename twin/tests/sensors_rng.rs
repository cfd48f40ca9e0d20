//! The twin's PRNG: reference vectors, ranges, moments, derived streams.

use twin::rng::{Rng, SplitMix64, mix64};

#[test]
fn splitmix64_and_xoshiro256starstar_match_their_reference_outputs() {
    // SplitMix64 from state 0 (the reference C implementation).
    let mut sm = SplitMix64::new(0);
    assert_eq!(sm.next_u64(), 0xE220_A839_7B1D_CDAF);
    assert_eq!(sm.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    assert_eq!(sm.next_u64(), 0x06C4_5D18_8009_454F);
    // xoshiro256** from the state {1, 2, 3, 4}.
    let mut x = Rng::from_state([1, 2, 3, 4]);
    assert_eq!(x.next_u64(), 11520);
    assert_eq!(x.next_u64(), 0);
    assert_eq!(x.next_u64(), 1_509_978_240);
    assert_eq!(x.next_u64(), 1_215_971_899_390_074_240);
    // The all-zero state would stick at 0; it is replaced.
    let mut z = Rng::from_state([0; 4]);
    assert!((0..4).any(|_| z.next_u64() != 0));
    assert_ne!(mix64(1), mix64(2));
}

#[test]
fn same_seed_same_stream_and_derived_streams_depend_only_on_seed_and_index() {
    let a: Vec<u64> = { let mut r = Rng::new(42); (0..100).map(|_| r.next_u64()).collect() };
    let b: Vec<u64> = { let mut r = Rng::new(42); (0..100).map(|_| r.next_u64()).collect() };
    assert_eq!(a, b);
    let c: Vec<u64> = { let mut r = Rng::new(43); (0..100).map(|_| r.next_u64()).collect() };
    assert_ne!(a, c);

    // derive(seed, i) is a pure function: same in any order, on any thread.
    let forward: Vec<u64> = (0..64).map(|i| Rng::derive(7, i).next_u64()).collect();
    let backward: Vec<u64> = (0..64).rev().map(|i| Rng::derive(7, i).next_u64()).collect::<Vec<_>>().into_iter().rev().collect();
    assert_eq!(forward, backward);
    let threaded: Vec<u64> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..64).map(|i| s.spawn(move || Rng::derive(7, i).next_u64())).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(forward, threaded);
    // All distinct, and different from another campaign seed's streams.
    let mut sorted = forward.clone();
    sorted.sort_unstable();
    sorted.dedup();
    assert_eq!(sorted.len(), 64);
    let other: Vec<u64> = (0..64).map(|i| Rng::derive(8, i).next_u64()).collect();
    assert!(forward.iter().zip(&other).all(|(x, y)| x != y));
    // (seed, index) is not (index, seed).
    assert_ne!(Rng::derive(1, 2).next_u64(), Rng::derive(2, 1).next_u64());
}

#[test]
fn neighbouring_streams_are_uncorrelated() {
    let n = 20_000;
    let mut r0 = Rng::derive(123, 0);
    let mut r1 = Rng::derive(123, 1);
    let (mut s0, mut s1, mut s01, mut q0, mut q1) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for _ in 0..n {
        let (a, b) = (r0.next_f64(), r1.next_f64());
        s0 += a;
        s1 += b;
        s01 += a * b;
        q0 += a * a;
        q1 += b * b;
    }
    let nf = n as f64;
    let cov = s01 / nf - s0 / nf * s1 / nf;
    let var0 = q0 / nf - (s0 / nf).powi(2);
    let var1 = q1 / nf - (s1 / nf).powi(2);
    let rho = cov / (var0 * var1).sqrt();
    // σ of a sample correlation is 1/√n = 0.007.
    assert!(rho.abs() < 0.03, "ρ = {rho}");
}

#[test]
fn uniform_and_gaussian_have_the_right_range_and_moments() {
    let mut r = Rng::new(2024);
    let n = 200_000;
    let mut sum = 0.0;
    let mut min: f64 = 1.0;
    let mut max: f64 = 0.0;
    for _ in 0..n {
        let u = r.next_f64();
        assert!((0.0..1.0).contains(&u));
        sum += u;
        min = min.min(u);
        max = max.max(u);
    }
    let mean = sum / n as f64;
    assert!((mean - 0.5).abs() < 0.003, "{mean}");
    assert!(min < 1e-4 && max > 1.0 - 1e-4);

    let mut r = Rng::new(99);
    let (mut s1, mut s2, mut s3, mut s4) = (0.0, 0.0, 0.0, 0.0);
    let mut beyond_2sigma = 0;
    for _ in 0..n {
        let z = r.gaussian();
        assert!(z.is_finite());
        s1 += z;
        s2 += z * z;
        s3 += z * z * z;
        s4 += z * z * z * z;
        if z.abs() > 2.0 {
            beyond_2sigma += 1;
        }
    }
    let nf = n as f64;
    let mean = s1 / nf;
    let var = s2 / nf - mean * mean;
    assert!(mean.abs() < 0.01, "mean {mean}");
    assert!((var - 1.0).abs() < 0.015, "variance {var}");
    assert!((s3 / nf).abs() < 0.03, "skew {}", s3 / nf);
    assert!((s4 / nf - 3.0).abs() < 0.08, "kurtosis {}", s4 / nf);
    let tail = beyond_2sigma as f64 / nf;
    assert!((tail - 0.0455).abs() < 0.003, "P(|z| > 2) = {tail}");

    let mut r = Rng::new(5);
    let v: Vec<f64> = (0..10_000).map(|_| r.normal(3.0, 0.5)).collect();
    let m = v.iter().sum::<f64>() / v.len() as f64;
    assert!((m - 3.0).abs() < 0.03);
    let mut r = Rng::new(5);
    assert!((0..1000).all(|_| { let u = r.uniform(-2.0, 1.0); (-2.0..1.0).contains(&u) }));
}
