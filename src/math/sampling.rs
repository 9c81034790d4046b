//! Deterministic sampling: every random number is a pure function of
//! `(seed, pixel, sample index, dimension)` (DESIGN.md §10). No thread-local or
//! stateful RNG exists in staa, so a frame is bit-identical for any thread count,
//! tile size or crop window.
//!
//! * [`sobol_owen`] — Owen-scrambled Sobol points (Burley, "Practical Hash-based
//!   Owen Scrambling", JCGT 2020): the index is shuffled by a nested uniform
//!   scramble, each dimension scrambled with its own seed. Stratified for every
//!   power-of-two prefix, decorrelated between pixels.
//! * [`PixelStream::stratum_f64`] — the extra coordinate that makes the first `2^k`
//!   points of a stream's dimensions 0 and 1 a (0, k, 3)-net: the Hammersley
//!   coordinate `i / 2^k` of each point's place in its block, Owen-scrambled under a
//!   salt (one independent replica per salt, each jointly stratified with the
//!   positions: the temporal jitter of the analytic method, DESIGN.md §5).
//! * [`uniform`] — a hashed uniform number for dimensions beyond the Sobol table
//!   (temporal refinement, etc.).

/// Number of Sobol dimensions with direction numbers in the table.
pub const SOBOL_DIMS: usize = 6;

/// Joe–Kuo (new-joe-kuo-6.21201) parameters `(s, a, m)` for dimensions 2..=6; dimension
/// 1 is the van der Corput sequence.
const JOE_KUO: [(u32, u32, [u32; 4]); SOBOL_DIMS - 1] = [
    (1, 0, [1, 0, 0, 0]),
    (2, 1, [1, 3, 0, 0]),
    (3, 1, [1, 3, 1, 0]),
    (3, 2, [1, 1, 1, 0]),
    (4, 1, [1, 1, 3, 3]),
];

const fn direction_numbers() -> [[u32; 32]; SOBOL_DIMS] {
    let mut v = [[0u32; 32]; SOBOL_DIMS];
    let mut i = 0;
    while i < 32 {
        v[0][i] = 1u32 << (31 - i);
        i += 1;
    }
    let mut d = 1;
    while d < SOBOL_DIMS {
        let (s, a, m) = JOE_KUO[d - 1];
        let s = s as usize;
        let mut i = 0;
        while i < 32 {
            if i < s {
                v[d][i] = m[i] << (31 - i);
            } else {
                let mut x = v[d][i - s] ^ (v[d][i - s] >> s);
                let mut k = 1;
                while k < s {
                    if (a >> (s - 1 - k)) & 1 == 1 {
                        x ^= v[d][i - k];
                    }
                    k += 1;
                }
                v[d][i] = x;
            }
            i += 1;
        }
        d += 1;
    }
    v
}

static DIRECTIONS: [[u32; 32]; SOBOL_DIMS] = direction_numbers();

/// Dimension 1 of the Sobol sequence byte by byte: entry `[b][v]` is the XOR of
/// the direction numbers of the set bits of `v << 8b` (the pixel positions'
/// second coordinate in four lookups; the first, van der Corput, is the index's
/// bit reversal).
static DIM1_BYTES: [[u32; 256]; 4] = dim1_bytes();

const fn dim1_bytes() -> [[u32; 256]; 4] {
    let v = direction_numbers()[1];
    let mut t = [[0u32; 256]; 4];
    let mut b = 0;
    while b < 4 {
        let mut x = 0;
        while x < 256 {
            let mut acc = 0u32;
            let mut k = 0;
            while k < 8 {
                if (x >> k) & 1 == 1 {
                    acc ^= v[8 * b + k];
                }
                k += 1;
            }
            t[b][x] = acc;
            x += 1;
        }
        b += 1;
    }
    t
}

/// The unscrambled Sobol point `index` in dimension `dim` as a 32-bit fraction.
pub fn sobol_u32(index: u32, dim: usize) -> u32 {
    let v = &DIRECTIONS[dim % SOBOL_DIMS];
    let mut x = 0u32;
    let mut i = index;
    // Over the set bits only: the streams' indices are scrambled 32-bit words, and
    // a test of every bit mispredicts half the time.
    while i != 0 {
        x ^= v[i.trailing_zeros() as usize];
        i &= i - 1;
    }
    x
}

/// Laine–Karras style hash permutation used for nested uniform scrambling.
#[inline]
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Owen scrambling (nested uniform) of a 32-bit fraction.
#[inline]
pub fn nested_uniform_scramble(x: u32, seed: u32) -> u32 {
    laine_karras(x.reverse_bits(), seed).reverse_bits()
}

/// A 64-bit finaliser (SplitMix64) used to derive all seeds.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Hash of a tuple of words: the pure function every random number comes from.
#[inline]
pub fn hash(words: &[u64]) -> u64 {
    let mut h = 0x5851_f42d_4c95_7f2d_u64;
    for &w in words {
        h = mix64(h ^ w);
    }
    h
}

/// A 32-bit fraction to `[0, 1)` in `f32` (24 significant bits, never 1.0).
#[inline]
pub fn to_unit_f32(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// A 32-bit fraction to `[0, 1)` in `f64`.
#[inline]
pub fn to_unit_f64(x: u32) -> f64 {
    x as f64 * (1.0 / 4_294_967_296.0)
}

/// Identifies a pixel's sample stream: `(seed, px, py)`, hashed once per pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelStream {
    key: u64,
}

impl PixelStream {
    /// The stream of pixel `(px, py)` under the render seed, for one purpose
    /// (`domain` separates e.g. visibility positions from shading positions).
    pub fn new(seed: u64, px: u32, py: u32, domain: u64) -> Self {
        PixelStream { key: hash(&[seed, ((px as u64) << 32) | py as u64, domain]) }
    }

    /// Owen-scrambled Sobol point `index`, dimension `dim < SOBOL_DIMS`, in `[0, 1)`.
    pub fn sobol(&self, index: u32, dim: usize) -> f32 {
        to_unit_f32(self.sobol_u32(index, dim))
    }

    pub fn sobol_f64(&self, index: u32, dim: usize) -> f64 {
        to_unit_f64(self.sobol_u32(index, dim))
    }

    /// Dimensions 0 and 1 of point `index` together (the pixel position),
    /// `(self.sobol_f64(index, 0), self.sobol_f64(index, 1))` bit for bit: one index
    /// shuffle, dimension 0 as its bit reversal, dimension 1 from [`DIM1_BYTES`].
    pub fn sobol2_f64(&self, index: u32) -> (f64, f64) {
        let i = self.shuffled(index);
        let x0 = i.reverse_bits();
        let t = &DIM1_BYTES;
        let x1 = t[0][(i & 0xff) as usize] ^ t[1][(i >> 8 & 0xff) as usize] ^ t[2][(i >> 16 & 0xff) as usize] ^ t[3][(i >> 24) as usize];
        (to_unit_f64(nested_uniform_scramble(x0, self.dim_seed(0))), to_unit_f64(nested_uniform_scramble(x1, self.dim_seed(1))))
    }

    fn sobol_u32(&self, index: u32, dim: usize) -> u32 {
        nested_uniform_scramble(sobol_u32(self.shuffled(index), dim), self.dim_seed(dim))
    }

    /// The Owen scramble's seed of dimension `dim` of this stream.
    #[inline]
    fn dim_seed(&self, dim: usize) -> u32 {
        mix64(self.key ^ (dim as u64).wrapping_mul(0xa076_1d64_78bd_642f)) as u32
    }

    /// The stream's index shuffle (Burley 2020: a nested uniform scramble of the
    /// index). It maps every aligned block of `2^k` indices onto an aligned block of
    /// `2^k` Sobol indices, so each power-of-two prefix of the stream is a whole
    /// block of the Sobol sequence (a net).
    #[inline]
    fn shuffled(&self, index: u32) -> u32 {
        nested_uniform_scramble(index, self.key as u32)
    }

    /// The joint stratum coordinate of point `index` among the stream's first `2^bits`
    /// points, under its own Owen scramble for `salt`, in `[0, 1)`.
    ///
    /// The first `2^bits` points are one aligned block of the Sobol sequence; their
    /// places `r` in it (the low `bits` bits of the shuffled index) are all distinct.
    /// The coordinate is `r / 2^bits`, Owen-scrambled: with dimensions 0 and 1 (a
    /// (0, 2)-sequence in base 2) that makes the block a **(0, bits, 3)-net** — every
    /// box `[a/2^i, (a+1)/2^i) × [b/2^j, …) × [c/2^l, …)` with `i + j + l = bits` holds
    /// exactly one point — for every salt (each salt's scramble is a digit
    /// permutation, which keeps the net). Marginally each value is uniform in
    /// `[0, 1)`, whatever `bits`; points beyond `2^bits` (or fewer than `2^bits`
    /// points) are still uniform, only less evenly spread.
    pub fn stratum_f64(&self, index: u32, bits: u32, salt: u64) -> f64 {
        self.stratum_scrambled(self.stratum_word(index, bits), salt)
    }

    /// The unscrambled coordinate of [`PixelStream::stratum_f64`] (the same for
    /// every salt): point `index`'s place among `2^bits`, as a 32-bit fraction.
    #[inline]
    pub fn stratum_word(&self, index: u32, bits: u32) -> u32 {
        if bits == 0 {
            0
        } else {
            self.shuffled(index) << (32 - bits.min(32))
        }
    }

    /// [`PixelStream::stratum_f64`] from its [`PixelStream::stratum_word`].
    #[inline]
    pub fn stratum_scrambled(&self, word: u32, salt: u64) -> f64 {
        let seed = mix64(self.key ^ mix64(salt ^ 0x7374_7261_7475_6d00)) as u32; // "stratum"
        to_unit_f64(nested_uniform_scramble(word, seed))
    }

    /// Dimension 2 of the stream's point `index`, under its own Owen scramble for
    /// `salt`, in `[0, 1)`. Unlike [`PixelStream::stratum_f64`] it needs no point
    /// count: every power-of-two prefix of the stream, with dimensions 0 and 1, is a
    /// (1, k, 3)-net (Sobol's first three dimensions), so a stream that grows keeps
    /// its points jointly stratified in `(x, y, t)`; each value alone is uniform.
    pub fn sequence_f64(&self, index: u32, salt: u64) -> f64 {
        self.sequence_scrambled(self.sequence_word(index), salt)
    }

    /// The unscrambled coordinate of [`PixelStream::sequence_f64`] (the same for
    /// every salt): Sobol dimension 2 of point `index`'s shuffled index.
    #[inline]
    pub fn sequence_word(&self, index: u32) -> u32 {
        sobol_u32(self.shuffled(index), 2)
    }

    /// [`PixelStream::sequence_f64`] from its [`PixelStream::sequence_word`].
    #[inline]
    pub fn sequence_scrambled(&self, word: u32, salt: u64) -> f64 {
        let seed = mix64(self.key ^ mix64(salt ^ 0x7365_7175_656e_6365)) as u32; // "sequence"
        to_unit_f64(nested_uniform_scramble(word, seed))
    }

    /// A hashed uniform number in `[0, 1)` for `(index, dim, extra)`.
    pub fn uniform(&self, index: u32, dim: u32, extra: u32) -> f64 {
        let h = hash(&[self.key, ((index as u64) << 32) | dim as u64, extra as u64]);
        (h >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn direction_numbers_match_known_sobol_prefix() {
        // Second Sobol dimension (natural order): 0, 1/2, 3/4, 1/4, 5/8, 1/8, 3/8, 7/8.
        let expected = [0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875];
        for (i, e) in expected.iter().enumerate() {
            assert_eq!(to_unit_f64(sobol_u32(i as u32, 1)), *e, "index {i}");
        }
        // First dimension is van der Corput.
        assert_eq!(to_unit_f64(sobol_u32(3, 0)), 0.75);
    }

    #[test]
    fn sobol_points_are_the_xor_of_the_direction_numbers_of_the_index_bits() {
        // The definition, bit by bit, against the set-bit loop, on full 32-bit
        // indices (the shuffled ones the streams use).
        for k in 0..2000u64 {
            let index = (mix64(k) >> 7) as u32 | if k % 7 == 0 { 1 << 31 } else { 0 };
            for (dim, v) in DIRECTIONS.iter().enumerate() {
                let naive = (0..32).filter(|b| index >> b & 1 == 1).fold(0u32, |x, b| x ^ v[b]);
                assert_eq!(sobol_u32(index, dim), naive, "index {index:#x} dim {dim}");
            }
        }
        assert_eq!(sobol_u32(0, 3), 0);
        assert_eq!(sobol_u32(u32::MAX, 1), (0..32).fold(0, |x, b| x ^ DIRECTIONS[1][b]));
    }

    #[test]
    fn the_position_pair_is_dimensions_0_and_1() {
        for k in 0..1000u64 {
            let index = (mix64(k) >> 3) as u32;
            assert_eq!(sobol_u32(index, 0), index.reverse_bits(), "dimension 0 is van der Corput");
        }
        for (k, seed) in [0u64, 7, u64::MAX].into_iter().enumerate() {
            let s = PixelStream::new(seed, 3 + k as u32, 11, 5);
            for index in (0..300).chain([u32::MAX - 1, u32::MAX]) {
                let (u, v) = s.sobol2_f64(index);
                assert_eq!((u.to_bits(), v.to_bits()), (s.sobol_f64(index, 0).to_bits(), s.sobol_f64(index, 1).to_bits()), "index {index}");
            }
        }
    }

    #[test]
    fn scrambled_points_are_stratified_per_power_of_two() {
        // Any 2^k prefix of an Owen-scrambled Sobol sequence has one point per
        // elementary 1/2^k interval in each dimension, and (0,2)-net stratification
        // in 2D for dims 0 and 1.
        let s = PixelStream::new(7, 3, 5, 0);
        for dim in 0..SOBOL_DIMS {
            let n = 64u32;
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let x = s.sobol_f64(i, dim);
                assert!((0.0..1.0).contains(&x));
                let cell = (x * n as f64) as usize;
                assert!(!seen[cell], "dim {dim} cell {cell} twice");
                seen[cell] = true;
            }
        }
        let n = 16u32;
        let mut grid = [[false; 4]; 4];
        for i in 0..n {
            let x = (s.sobol_f64(i, 0) * 4.0) as usize;
            let y = (s.sobol_f64(i, 1) * 4.0) as usize;
            assert!(!grid[x][y], "2D stratum ({x},{y}) twice");
            grid[x][y] = true;
        }
    }

    #[test]
    fn the_stratum_coordinate_makes_each_power_of_two_prefix_a_0_m_3_net() {
        for pixel in 0..6u32 {
            let s = PixelStream::new(11, pixel, 2 * pixel + 1, 3);
            for bits in 0..=7u32 {
                let n = 1u32 << bits;
                for salt in [0u64, 1, 1 << 32 | 5, u64::MAX] {
                    let pts: Vec<[f64; 3]> = (0..n)
                        .map(|i| [s.sobol_f64(i, 0), s.sobol_f64(i, 1), s.stratum_f64(i, bits, salt)])
                        .collect();
                    // Every split of `bits` into elementary intervals per axis.
                    for i in 0..=bits {
                        for j in 0..=bits - i {
                            let l = bits - i - j;
                            let mut seen = vec![false; n as usize];
                            for p in &pts {
                                assert!(p.iter().all(|c| (0.0..1.0).contains(c)));
                                let cell = ((p[0] * (1u64 << i) as f64) as usize) << (j + l)
                                    | ((p[1] * (1u64 << j) as f64) as usize) << l
                                    | (p[2] * (1u64 << l) as f64) as usize;
                                assert!(!seen[cell], "pixel {pixel}, bits {bits}, salt {salt}: box {i},{j},{l} twice");
                                seen[cell] = true;
                            }
                        }
                    }
                }
            }
        }
    }

    /// The growing stream's time coordinate: every power-of-two prefix, with
    /// dimensions 0 and 1, is a (1, k, 3)-net (each elementary box of volume
    /// `2^(1-k)` holds exactly two of its `2^k` points), whatever the salt; alone it
    /// is stratified in `1/2^k` for every prefix, and uniform over pixels.
    #[test]
    fn the_sequence_coordinate_makes_each_power_of_two_prefix_a_1_m_3_net() {
        for pixel in 0..6u32 {
            let s = PixelStream::new(11, pixel, 2 * pixel + 1, 3);
            for salt in [0u64, 1, 1 << 32 | 5, u64::MAX] {
                let pts: Vec<[f64; 3]> =
                    (0..256).map(|i| [s.sobol_f64(i, 0), s.sobol_f64(i, 1), s.sequence_f64(i, salt)]).collect();
                for bits in 1..=8u32 {
                    let n = 1usize << bits;
                    let mut strata = vec![false; n];
                    for p in &pts[..n] {
                        let k = (p[2] * n as f64) as usize;
                        assert!(!strata[k], "pixel {pixel}, salt {salt}, prefix {n}: stratum {k} twice");
                        strata[k] = true;
                    }
                    let b = bits - 1;
                    for i in 0..=b {
                        for j in 0..=b - i {
                            let l = b - i - j;
                            let mut count = vec![0u8; 1 << b];
                            for p in &pts[..n] {
                                let cell = ((p[0] * (1u64 << i) as f64) as usize) << (j + l)
                                    | ((p[1] * (1u64 << j) as f64) as usize) << l
                                    | (p[2] * (1u64 << l) as f64) as usize;
                                count[cell] += 1;
                            }
                            assert!(count.iter().all(|&c| c == 2), "pixel {pixel}, salt {salt}, prefix {n}: box {i},{j},{l}");
                        }
                    }
                }
            }
        }
        let mut bins = [0u32; 16];
        for p in 0..32_000u32 {
            bins[(PixelStream::new(1, p % 200, p / 200, 0).sequence_f64(5, 7) * 16.0) as usize] += 1;
        }
        assert!(bins.iter().all(|&c| (c as f64 - 2000.0).abs() < 5.0 * 2000f64.sqrt()), "{bins:?}");
    }

    #[test]
    fn the_stratum_coordinate_is_uniform_and_differs_between_salts() {
        // Over many pixels, one point's coordinate (for a fixed index, a fixed
        // number of bits) fills [0, 1) evenly: a histogram of 16 bins, 32 000 draws.
        for (index, bits) in [(0u32, 0u32), (3, 2), (5, 3), (9, 4), (20, 4)] {
            let mut bins = [0u32; 16];
            let n = 32_000u32;
            for p in 0..n {
                let s = PixelStream::new(1, p % 200, p / 200, 0);
                bins[(s.stratum_f64(index, bits, 7) * 16.0) as usize] += 1;
            }
            let expect = n as f64 / 16.0;
            for (b, &c) in bins.iter().enumerate() {
                assert!((c as f64 - expect).abs() < 5.0 * expect.sqrt(), "index {index}, bits {bits}: bin {b} has {c}");
            }
        }
        let s = PixelStream::new(1, 2, 3, 4);
        assert_ne!(s.stratum_f64(1, 3, 0), s.stratum_f64(1, 3, 1));
        assert_eq!(s.stratum_f64(1, 3, 9), PixelStream::new(1, 2, 3, 4).stratum_f64(1, 3, 9));
    }

    #[test]
    fn streams_differ_between_pixels_and_are_reproducible() {
        let a = PixelStream::new(1, 10, 20, 0);
        let b = PixelStream::new(1, 11, 20, 0);
        let c = PixelStream::new(1, 10, 20, 0);
        assert_ne!(a.sobol(0, 0), b.sobol(0, 0));
        assert_eq!(a.sobol(5, 2), c.sobol(5, 2));
        assert_eq!(a.uniform(3, 4, 5), c.uniform(3, 4, 5));
        assert_ne!(a.uniform(3, 4, 5), a.uniform(3, 4, 6));
    }

    #[test]
    fn uniform_mean_is_half() {
        let s = PixelStream::new(42, 0, 0, 9);
        let n = 100_000;
        let mean: f64 = (0..n).map(|i| s.uniform(i, 0, 0)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
    }
}
