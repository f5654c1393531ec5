//! Every instruction set's vectors against the portable ones, operation by operation.

use super::scalar::{Scalar, V};
use super::*;
use proptest::prelude::*;

/// A vector's lanes, widened.
fn lanes_of<L: Lanes>(v: L) -> Vec<u64>
where
    L::E: Into<u64> + Default,
{
    let mut out = vec![L::E::default(); L::N];
    // SAFETY: `out` holds `N` lanes.
    unsafe { v.store(out.as_mut_ptr()) };
    out.into_iter().map(Into::into).collect()
}

/// # Safety
///
/// `v` holds `N` lanes.
unsafe fn load<L: Lanes>(v: &[L::E]) -> L {
    assert!(v.len() >= L::N);
    // SAFETY: checked just above.
    unsafe { L::load(v.as_ptr()) }
}

/// The results of every [`Lanes`] operation on `a` and `b`.
fn common<L: Lanes>(a: &[L::E], b: &[L::E], out: &mut Vec<Vec<u64>>)
where
    L::E: Into<u64> + Default,
{
    // SAFETY: the callers pass `N` lanes.
    let (x, y) = unsafe { (load::<L>(a), load::<L>(b)) };
    out.push(lanes_of(L::splat(a[3])));
    out.push(lanes_of(L::iota()));
    out.push(lanes_of(x.add(y)));
    out.push(lanes_of(x.sub(y)));
    out.push(lanes_of(x.min(y)));
    out.push(lanes_of(x.max(y)));
    out.push(lanes_of(x.ge(y)));
    out.push(lanes_of(L::select(x.ge(y), x, y)));
    out.push(lanes_of(L::select(y.ge(x), x, y)));
    out.push(vec![x.hmin().into(), y.hmin().into()]);
    out.push(lanes_of(x.hmin_splat()));
    let first = |v: L, m: L| v.first_eq(m).map_or(u64::MAX, |i| i as u64);
    out.push(vec![
        first(x, y),
        first(x, x.hmin_splat()),
        first(y, L::splat(b[5])),
    ]);
}

/// The results of every per-pixel cost operation of `S` ([`Isa::Cost16`]), widened.
fn costs<S: Isa>(a8: &[u8], b8: &[u8], w: &[u16], c64: &[u64], c32: &[u32]) -> Vec<Vec<u64>> {
    let b: &[u8; 16] = b8[..16].try_into().unwrap();
    let b2: &[u8; 16] = b8[16..].try_into().unwrap();
    let (b32, a32): (&[u8; 32], &[u8; 32]) = (b8.try_into().unwrap(), a8.try_into().unwrap());
    let h: &[u64; 16] = c64[1..].try_into().unwrap();
    let h32: &[u32; 16] = c32[1..].try_into().unwrap();
    // SAFETY: 16 words.
    let w = unsafe { load::<S::U16>(w) };
    let sad = S::absdiff16(a8[0], b);
    let [d0, d1] = S::absdiff_delta32(a8[1], b32, a8[2], a32);
    vec![
        lanes_of(S::widen_costs(sad)),
        lanes_of(S::add_costs(w, S::hamming16(c64[0], h))),
        lanes_of(S::sub_costs(w, S::hamming16_32(c32[0], h32))),
        lanes_of(S::delta_costs(S::absdiff16(a8[3], b2), sad)),
        lanes_of(S::sub_costs(S::add_costs(w, sad), S::hamming16(c64[0], h))),
        lanes_of(d0),
        lanes_of(d1),
    ]
}

/// The results of every operation of `S`'s vectors.
fn all<S: Isa>(
    a8: &[u8],
    b8: &[u8],
    a16: &[u16],
    b16: &[u16],
    a32: &[u32],
    b32: &[u32],
) -> Vec<Vec<u64>> {
    let mut out = Vec::new();
    common::<S::U8>(a8, b8, &mut out);
    common::<S::U16>(a16, b16, &mut out);
    common::<S::U32>(a32, b32, &mut out);
    // SAFETY: 32 lanes each.
    let (x, y) = unsafe { (load::<S::U8>(a8), load::<S::U8>(b8)) };
    out.push(lanes_of(x.adds(y)));
    out.push(lanes_of(x.below(y)));
    out.push(lanes_of(x.above(y)));
    let (lo, hi) = x.widening_add(y);
    out.push(lanes_of(lo));
    out.push(lanes_of(hi));
    // SAFETY: 32 bytes, 16 words.
    let (b, w) = unsafe { (S::U16::load_bytes(a8.as_ptr().add(7)), load::<S::U16>(a16)) };
    out.push(lanes_of(b));
    out.push(lanes_of(w.shl::<6>()));
    out.push(lanes_of(w.or(b)));
    out.push(lanes_of(w.shl_by(a8[0] as u32 % 16)));
    out.push(lanes_of(w.mulhi(b)));
    out.push(lanes_of(w.mulhi(w)));
    let mut bytes = [0u8; 16];
    // SAFETY: 16 readable bytes of `b8`, 16 writable ones of `bytes`.
    unsafe { S::U16::load_bytes(b8.as_ptr()).store_bytes(bytes.as_mut_ptr()) };
    out.push(bytes.iter().map(|&v| v as u64).collect());
    // SAFETY: 16 words.
    out.push(lanes_of(unsafe { S::U32::load_words(a16.as_ptr().add(3)) }));
    out
}

/// Lanes from the whole range, or from a few small values (ties, so compares and
/// minima meet equal lanes).
fn lane<E: Arbitrary + From<u8> + 'static>() -> impl Strategy<Value = E> {
    prop_oneof![any::<E>(), (0u8..3).prop_map(E::from)]
}

proptest! {
    #[test]
    fn every_instruction_set_computes_what_the_portable_one_does(
        a8 in prop::collection::vec(lane::<u8>(), 32),
        b8 in prop::collection::vec(lane::<u8>(), 32),
        a16 in prop::collection::vec(lane::<u16>(), 16),
        b16 in prop::collection::vec(lane::<u16>(), 16),
        a32 in prop::collection::vec(lane::<u32>(), 8),
        b32 in prop::collection::vec(lane::<u32>(), 8),
        c64 in prop::collection::vec(any::<u64>(), 17),
        c32 in prop::collection::vec(any::<u32>(), 17),
    ) {
        let mut portable = all::<Scalar>(&a8, &b8, &a16, &b16, &a32, &b32);
        portable.extend(costs::<Scalar>(&a8, &b8, &a16, &c64, &c32));
        #[cfg(target_arch = "x86_64")]
        if crate::base::cpu::detect_avx2() {
            let mut avx2 = all::<avx2::Avx2>(&a8, &b8, &a16, &b16, &a32, &b32);
            avx2.extend(costs::<avx2::Avx2>(&a8, &b8, &a16, &c64, &c32));
            prop_assert_eq!(&avx2, &portable);
        }
        #[cfg(target_arch = "aarch64")]
        {
            let mut neon = all::<neon::Neon>(&a8, &b8, &a16, &b16, &a32, &b32);
            neon.extend(costs::<neon::Neon>(&a8, &b8, &a16, &c64, &c32));
            prop_assert_eq!(&neon, &portable);
        }
        let _ = portable;
    }
}

/// The portable vectors define the others; what they define, on one example.
#[test]
fn the_portable_byte_operations_mean_what_their_docs_say() {
    let a = V::<u8, 32>(std::array::from_fn(|i| 10 + i as u8));
    let b = V::<u8, 32>(std::array::from_fn(|i| 200 + i as u8));
    assert_eq!(a.below(b).0[..3], [231, 10, 11]);
    assert_eq!(a.above(b).0[29..], [40, 41, 200]);
    assert_eq!(a.adds(b).0[0], 210);
    assert_eq!(a.adds(b).0[31], 255);
    let (lo, hi) = a.widening_add(b);
    assert_eq!((lo.0[0], hi.0[15]), (210, 41 + 231));
    assert_eq!(a.hmin_splat(), V([10; 32]));
    assert_eq!(V::<u16, 16>::iota().shl::<6>().0[3], 192);
    let codes: [u64; 16] = std::array::from_fn(|i| (1u64 << i) - 1);
    assert_eq!(Scalar::hamming16(0, &codes).0[5], 5);
    assert_eq!(Scalar::absdiff16(7, &[9; 16]).0[0], 2);
}
