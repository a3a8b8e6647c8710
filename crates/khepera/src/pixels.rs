//! Image rows as the camera composes them: one `u32` per pixel, its rgb bytes in the low three
//! (so that a row's layers of spans are painted with selects over whole words), packed to rgb8
//! at the end. Packing has a portable version and an AVX2 one that give the same bytes.
//!
//! The AVX2 kernel calls `std::arch` intrinsics, which are safe inside a function compiled for
//! AVX2; vectors are moved in and out of arrays with `bytemuck`, so there is no `unsafe`. It is
//! reachable only from code compiled for AVX2 (the camera's AVX2 version, see ARCHITECTURE,
//! "Targets").

use crate::world::Rgb;

/// A colour as a pixel of a row being composed: its bytes in the low three of a `u32`.
#[inline(always)]
pub(crate) fn pixel([r, g, b]: Rgb) -> u32 {
    u32::from_le_bytes([r, g, b, 0])
}

/// Writes a composed row's pixels as rgb8 (`row` holds three bytes per pixel of `px`): four
/// bytes a pixel, each store's fourth byte overwritten by the next pixel's, in groups of four
/// pixels whose offsets the compiler sees.
#[inline(always)]
pub(crate) fn pack_row(px: &[u32], row: &mut [u8]) {
    let mut quads = row.chunks_exact_mut(12);
    let mut fours = px.chunks_exact(4);
    for (q, p) in (&mut quads).zip(&mut fours) {
        q[0..4].copy_from_slice(&p[0].to_le_bytes());
        q[3..7].copy_from_slice(&p[1].to_le_bytes());
        q[6..10].copy_from_slice(&p[2].to_le_bytes());
        q[9..12].copy_from_slice(&p[3].to_le_bytes()[..3]);
    }
    for (o, &p) in quads
        .into_remainder()
        .chunks_exact_mut(3)
        .zip(fours.remainder())
    {
        o.copy_from_slice(&p.to_le_bytes()[..3]);
    }
}

/// [`pack_row`] with AVX2: 32 pixels a step, four loads, four byte shuffles, four word
/// permutations, three blends and three whole 32-byte stores; then eight pixels a step, and
/// the portable loop for the rest.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn pack_row_avx2(px: &[u32], row: &mut [u8]) {
    use std::arch::x86_64::{
        __m256i, _mm256_blend_epi32, _mm256_permutevar8x32_epi32, _mm256_setr_epi32,
        _mm256_setr_epi8, _mm256_shuffle_epi8,
    };
    // Within each 128-bit lane, the rgb bytes of its four pixels to the lane's low 12 bytes,
    // three words: words 0, 1, 2 and 4, 5, 6 of a vector hold eight pixels' 24 bytes.
    #[rustfmt::skip]
    let bytes = _mm256_setr_epi8(
        0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1,
        0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1,
    );
    // 32 pixels are 24 words, three stores of eight: the four vectors' six words each, placed
    // where their stores take them (a word a blend does not take is any).
    let to_words = [
        _mm256_setr_epi32(0, 1, 2, 4, 5, 6, 0, 0),
        _mm256_setr_epi32(2, 4, 5, 6, 0, 0, 0, 1),
        _mm256_setr_epi32(5, 6, 0, 0, 0, 1, 2, 4),
        _mm256_setr_epi32(0, 0, 0, 1, 2, 4, 5, 6),
    ];
    let mut blocks = px.chunks_exact(32);
    let mut outs = row.chunks_exact_mut(96);
    for (block, out) in (&mut blocks).zip(&mut outs) {
        let v: [__m256i; 4] = bytemuck::cast(<[u32; 32]>::try_from(block).expect("32 pixels"));
        let [a, b, c, d] = std::array::from_fn(|i| {
            _mm256_permutevar8x32_epi32(_mm256_shuffle_epi8(v[i], bytes), to_words[i])
        });
        let packed: [u8; 96] = bytemuck::cast([
            _mm256_blend_epi32::<0b1100_0000>(a, b),
            _mm256_blend_epi32::<0b1111_0000>(b, c),
            _mm256_blend_epi32::<0b1111_1100>(c, d),
        ]);
        out.copy_from_slice(&packed);
    }
    let mut eights = blocks.remainder().chunks_exact(8);
    let mut outs = outs.into_remainder().chunks_exact_mut(24);
    for (eight, out) in (&mut eights).zip(&mut outs) {
        let v: __m256i = bytemuck::cast(<[u32; 8]>::try_from(eight).expect("eight pixels"));
        let packed: [u8; 32] = bytemuck::cast(_mm256_permutevar8x32_epi32(
            _mm256_shuffle_epi8(v, bytes),
            to_words[0],
        ));
        out.copy_from_slice(&packed[..24]);
    }
    pack_row(eights.remainder(), outs.into_remainder());
}

/// [`pack_row`] through the AVX2 kernel where this CPU has AVX2, for tests of the two against
/// each other.
#[cfg(test)]
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn pack_row_dispatched(px: &[u32], row: &mut [u8]) {
    multiversion::target::match_target! {
        "x86_64+avx2" => pack_row_avx2(px, row),
        _ => pack_row(px, row),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 kernel (where the CPU has it) writes the same bytes as the portable loop for
    /// every width from 0 to 100, and nothing past the row.
    #[test]
    fn dispatched_packing_equals_the_portable_loop() {
        let mut rnd = crate::testing::uniform(0xfeed);
        for w in 0..=100 {
            let px: Vec<u32> = (0..w).map(|_| (rnd() * 16_777_215.0) as u32).collect();
            let mut a = vec![0xaau8; 3 * w + 40];
            let mut b = a.clone();
            pack_row(&px, &mut a[..3 * w]);
            pack_row_dispatched(&px, &mut b[..3 * w]);
            assert_eq!(a, b, "width {w}");
            for (i, &p) in px.iter().enumerate() {
                assert_eq!(
                    a[3 * i..3 * i + 3],
                    p.to_le_bytes()[..3],
                    "width {w}, pixel {i}"
                );
            }
        }
    }
}
