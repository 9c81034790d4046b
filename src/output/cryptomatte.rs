//! Cryptomatte building blocks: ID hashes, their float encoding, the manifest, the
//! EXR header attributes and channel names, and the ranking of a pixel's
//! per-object coverage into rank channels.
//!
//! Cryptomatte is the open ID-matte standard read by Nuke, Fusion, Natron and
//! Blender's compositor. The rules below follow the specification and the
//! reference implementation, both in Psyop's `Cryptomatte` repository:
//! `specification/cryptomatte_specification.pdf` (version 1.2.0; version 1.1.0 as
//! `.rtf`), and `nuke/cryptomatte_utilities.py` (`mm3hash_float`, `layer_hash`,
//! `id_to_hex`), whose tests (`nuke/cryptomatte_utilities_tests.py`) give the test
//! vectors used here.
//!
//! * **IDs**: MurmurHash3_x86_32 (seed 0) of the name's UTF-8 bytes.
//! * **Float conversion** (`uint32_to_float32`): the hash's bits reinterpreted as an
//!   `f32`, except that an exponent of 0 (zero, subnormals) or 255 (inf, NaN) has
//!   its lowest bit flipped, i.e. becomes 1 or 254. The specification's prose calls
//!   this clamping the exponent to `[1, 254]`, its code XORs bit 23; the two agree.
//!   So an ID is never NaN, infinite, zero or subnormal; "no object" is 0.
//! * **Manifest**: a JSON object from name to the 8 lower-case hex digits of the ID
//!   *float's* bits.
//! * **Header**: `cryptomatte/<key>/name` (the layer's type name, e.g.
//!   `CryptoObject`), `/hash` = `MurmurHash3_32`, `/conversion` =
//!   `uint32_to_float32`, `/manifest`. The key is the first 7 hex digits of the
//!   type name's ID (the reference implementation's `layer_hash`: of the float's
//!   bits, which equal the hash's except for the exponent repair).
//! * **Channels**: `<type>00.R`, `.G`, `.B`, `.A`, `<type>01.R`, …: each group holds
//!   two ranks, R = ID and G = coverage of rank `2i`, B and A of rank `2i + 1`. The
//!   suggested default is 6 ranks (3 groups). The legacy preview layer (`<type>.RGB`)
//!   is deprecated by the specification and not written.
//! * **Ranking**: per pixel, each ID's filter-weighted coverage is summed over the
//!   pixel's samples and divided by the pixel's total filter weight; IDs are ranked
//!   by coverage, largest first (ties: smaller ID bits first, so the result does not
//!   depend on the order samples arrive in). Where no more objects meet than there
//!   are ranks, the coverages sum to the pixel's alpha.
//!
//! Pure functions and small types; nothing here writes files (the EXR writer takes
//! the channels and attributes like any other).

use std::collections::BTreeMap;

/// The `hash` attribute value.
pub const HASH: &str = "MurmurHash3_32";
/// The `conversion` attribute value.
pub const CONVERSION: &str = "uint32_to_float32";
/// The specification's suggested number of ranks.
pub const DEFAULT_RANKS: usize = 6;
/// Most ranks staa writes (64 channel groups).
pub const MAX_RANKS: usize = 128;

/// MurmurHash3_x86_32 (Austin Appleby's public-domain algorithm) of `data`.
pub fn murmur3_32(data: &[u8], seed: u32) -> u32 {
    const C1: u32 = 0xcc9e_2d51;
    const C2: u32 = 0x1b87_3593;
    let mix = |k: u32| k.wrapping_mul(C1).rotate_left(15).wrapping_mul(C2);
    let mut h = seed;
    let blocks = data.chunks_exact(4);
    let tail = blocks.remainder();
    for b in blocks {
        h ^= mix(u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        h = h.rotate_left(13).wrapping_mul(5).wrapping_add(0xe654_6b64);
    }
    if !tail.is_empty() {
        let mut k = 0u32;
        for (i, &byte) in tail.iter().enumerate() {
            k |= (byte as u32) << (8 * i);
        }
        h ^= mix(k);
    }
    h ^= data.len() as u32;
    h ^= h >> 16;
    h = h.wrapping_mul(0x85eb_ca6b);
    h ^= h >> 13;
    h = h.wrapping_mul(0xc2b2_ae35);
    h ^= h >> 16;
    h
}

/// The specification's `uint32_to_float32`: the hash's bits as an `f32` with the
/// exponent kept inside `[1, 254]`.
pub fn hash_to_float(hash: u32) -> f32 {
    let exponent = (hash >> 23) & 0xff;
    let bits = if exponent == 0 || exponent == 255 { hash ^ (1 << 23) } else { hash };
    f32::from_bits(bits)
}

/// A Cryptomatte ID: the float a name is written as.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CryptoId(pub f32);

impl CryptoId {
    /// The ID of `name` (its UTF-8 bytes, hashed with seed 0).
    pub fn of_name(name: &str) -> CryptoId {
        CryptoId(hash_to_float(murmur3_32(name.as_bytes(), 0)))
    }

    /// The ID from the 8 hex digits of a manifest entry.
    pub fn from_hex(hex: &str) -> Option<CryptoId> {
        if hex.len() != 8 {
            return None;
        }
        u32::from_str_radix(hex, 16).ok().map(|b| CryptoId(f32::from_bits(b)))
    }

    pub fn bits(self) -> u32 {
        self.0.to_bits()
    }

    /// The manifest's form: 8 lower-case hex digits of the float's bits.
    pub fn hex(self) -> String {
        format!("{:08x}", self.bits())
    }
}

/// The 7-hex-digit key of a Cryptomatte layer in the header attributes.
pub fn layer_key(type_name: &str) -> String {
    let mut h = CryptoId::of_name(type_name).hex();
    h.truncate(7);
    h
}

/// Checks a layer type name: EXR channel names are `<type>NN.R`, so it must be
/// non-empty, printable ASCII without `.` or spaces, and short enough that the
/// attribute names stay within 255 bytes.
pub fn check_type_name(type_name: &str) -> Result<(), String> {
    if type_name.is_empty() || type_name.len() > 200 {
        return Err(format!("Cryptomatte layer name `{type_name}` must have 1 to 200 characters"));
    }
    if let Some(c) = type_name.chars().find(|c| !c.is_ascii_graphic() || *c == '.' || *c == '/') {
        return Err(format!(
            "Cryptomatte layer name `{type_name}` contains {c:?}: use letters, digits and `_` (no `.`, `/` or spaces)"
        ));
    }
    Ok(())
}

/// The channel names of a layer with `ranks` ranks: `<type>00.R`, `<type>00.G`, …,
/// four per group of two ranks (an odd rank count leaves the last group's B and A
/// at zero).
pub fn channel_names(type_name: &str, ranks: usize) -> Vec<String> {
    (0..ranks.div_ceil(2))
        .flat_map(|g| ["R", "G", "B", "A"].map(|c| format!("{type_name}{g:02}.{c}")))
        .collect()
}

/// Names and their IDs, for the manifest.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Manifest {
    names: BTreeMap<String, CryptoId>,
}

impl Manifest {
    pub fn new() -> Manifest {
        Manifest::default()
    }

    /// Adds `name` and returns its ID.
    pub fn insert(&mut self, name: &str) -> CryptoId {
        *self.names.entry(name.to_string()).or_insert_with(|| CryptoId::of_name(name))
    }

    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    pub fn get(&self, name: &str) -> Option<CryptoId> {
        self.names.get(name).copied()
    }

    /// The names whose ID is `id` (several on a hash collision).
    pub fn names_of(&self, id: CryptoId) -> Vec<&str> {
        self.names.iter().filter(|(_, v)| v.bits() == id.bits()).map(|(k, _)| k.as_str()).collect()
    }

    /// The manifest attribute's value: `{"name":"xxxxxxxx",…}`, names sorted.
    pub fn to_json(&self) -> String {
        let map: serde_json::Map<String, serde_json::Value> =
            self.names.iter().map(|(k, v)| (k.clone(), serde_json::Value::String(v.hex()))).collect();
        serde_json::Value::Object(map).to_string()
    }

    /// Reads a manifest the way a compositor does.
    pub fn from_json(text: &str) -> Result<Manifest, String> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("not a JSON manifest: {e}"))?;
        let obj = v.as_object().ok_or("a manifest is a JSON object")?;
        let mut names = BTreeMap::new();
        for (k, v) in obj {
            let id = v.as_str().and_then(CryptoId::from_hex).ok_or_else(|| format!("`{k}`: {v} is not 8 hex digits"))?;
            names.insert(k.clone(), id);
        }
        Ok(Manifest { names })
    }
}

/// The header attributes of one Cryptomatte layer (name, value), in this order:
/// `name`, `hash`, `conversion`, `manifest`.
pub fn header_attributes(type_name: &str, manifest: &Manifest) -> Vec<(String, String)> {
    let key = layer_key(type_name);
    vec![
        (format!("cryptomatte/{key}/name"), type_name.to_string()),
        (format!("cryptomatte/{key}/hash"), HASH.to_string()),
        (format!("cryptomatte/{key}/conversion"), CONVERSION.to_string()),
        (format!("cryptomatte/{key}/manifest"), manifest.to_json()),
    ]
}

/// One pixel's accumulated coverage per ID: the filter-weighted sum, over the
/// pixel's samples, of each object's coverage of the sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PixelCoverage {
    entries: Vec<(u32, f64)>,
}

impl PixelCoverage {
    pub fn new() -> PixelCoverage {
        PixelCoverage::default()
    }

    /// Adds `weight` (filter weight × the object's coverage of the sample) for `id`.
    pub fn add(&mut self, id: CryptoId, weight: f64) {
        match self.entries.iter_mut().find(|(b, _)| *b == id.bits()) {
            Some((_, w)) => *w += weight,
            None => self.entries.push((id.bits(), weight)),
        }
    }

    /// Adds another accumulation (of samples of the same pixel).
    pub fn merge(&mut self, other: &PixelCoverage) {
        for &(b, w) in &other.entries {
            self.add(CryptoId(f32::from_bits(b)), w);
        }
    }

    /// The (ID, coverage) of each rank, `ranks` of them: coverage is the weight
    /// divided by `total_weight` (the pixel's summed filter weight), ranked largest
    /// first; ranks without an object are `(0, 0)`. IDs with zero weight are left out.
    pub fn ranked(&self, total_weight: f64, ranks: usize) -> Vec<(f32, f32)> {
        let mut e: Vec<(u32, f64)> = self.entries.iter().copied().filter(|(_, w)| *w != 0.0).collect();
        e.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let scale = if total_weight != 0.0 { 1.0 / total_weight } else { 0.0 };
        (0..ranks)
            .map(|r| match e.get(r) {
                Some(&(b, w)) if scale != 0.0 => (f32::from_bits(b), (w * scale) as f32),
                _ => (0.0, 0.0),
            })
            .collect()
    }

    /// The pixel's channel values in [`channel_names`] order.
    pub fn channel_values(&self, total_weight: f64, ranks: usize) -> Vec<f32> {
        let mut v: Vec<f32> = self.ranked(total_weight, ranks).into_iter().flat_map(|(id, c)| [id, c]).collect();
        v.resize(4 * ranks.div_ceil(2), 0.0);
        v
    }
}

/// A matte decoded the way a compositor decodes one: the sum of the coverage of
/// every rank whose ID is exactly `id`, from one pixel's channel values
/// ([`channel_names`] order).
pub fn matte(channel_values: &[f32], id: CryptoId) -> f32 {
    channel_values
        .chunks_exact(2)
        .filter(|p| p[0].to_bits() == id.bits())
        .map(|p| p[1])
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Widely published MurmurHash3_x86_32 vectors, the same as the `mmh3` Python
    /// module (the one the reference implementation imports) gives.
    #[test]
    fn murmur3_reference_vectors() {
        assert_eq!(murmur3_32(b"", 0), 0);
        assert_eq!(murmur3_32(b"", 1), 0x514e_28b7);
        assert_eq!(murmur3_32(b"", 0xffff_ffff), 0x81f1_6f39);
        assert_eq!(murmur3_32(&[0, 0, 0, 0], 0), 0x2362_f9de);
        assert_eq!(murmur3_32(b"aaaa", 0x9747_b28c), 0x5a97_808a);
        assert_eq!(murmur3_32(b"aaa", 0x9747_b28c), 0x283e_0130);
        assert_eq!(murmur3_32(b"aa", 0x9747_b28c), 0x5d21_1726);
        assert_eq!(murmur3_32(b"a", 0x9747_b28c), 0x7fa0_9ea6);
        assert_eq!(murmur3_32(b"Hello, world!", 0x9747_b28c), 0x2488_4cba);
        assert_eq!(murmur3_32(b"The quick brown fox jumps over the lazy dog", 0x9747_b28c), 0x2fa8_26cd);
    }

    /// `mm3hash_float_values` of the reference implementation's tests
    /// (`nuke/cryptomatte_utilities_tests.py`), compared as single precision there.
    #[test]
    #[allow(clippy::excessive_precision)] // the reference's literals, verbatim
    fn reference_implementation_float_ids() {
        let cases: [(&str, f64); 6] = [
            ("hello", 6.0705627102400005616e-17),
            ("cube", -4.08461912519e+15),
            ("sphere", 2.79018604383e+15),
            ("plane", 3.66557617593e-11),
            // "plane" in Bulgarian: the UTF-8 bytes are hashed, not code points.
            ("равнина", -1.3192631212399999468e-25),
            ("mädchen", 6.2361298211599995797e+25),
        ];
        for (name, want) in cases {
            assert_eq!(CryptoId::of_name(name).0, want as f32, "{name}");
        }
        // The specification's own worked examples (manifest and metadata keys).
        assert_eq!(CryptoId::of_name("bunny").hex(), "13851a76");
        assert_eq!(CryptoId::of_name("default").hex(), "42c9679f");
        assert_eq!(CryptoId::of_name("bunny_porcelain_mat").hex(), "b24b26d4");
        // Layer keys as the reference implementation's `layer_hash` makes them
        // (checked with the `mmh3` module it imports). The keys of the
        // specification's metadata example (`adb0a84`, ...) are only illustrative:
        // it says a key is any 7 characters, a hash of the name being a suggestion.
        assert_eq!(layer_key("CryptoObject"), "3ae39a5");
        assert_eq!(layer_key("CryptoMaterial"), "be359d6");
        assert_eq!(layer_key("CryptoAsset"), "f42029d");
        assert_eq!(murmur3_32("torus".as_bytes(), 0), 4053562365);
        assert_eq!(murmur3_32("равнина".as_bytes(), 0), 2518896926);
    }

    #[test]
    fn float_conversion_never_gives_nan_inf_zero_or_subnormal() {
        // Every exponent, both signs, mantissa ends.
        for exp in 0u32..256 {
            for sign in [0u32, 1] {
                for mant in [0u32, 1, 0x40_0000, 0x7f_ffff] {
                    let h = (sign << 31) | (exp << 23) | mant;
                    let f = hash_to_float(h);
                    assert!(f.is_normal(), "{h:#010x} -> {f}");
                    let e = (f.to_bits() >> 23) & 0xff;
                    assert_eq!(e, exp.clamp(1, 254), "the prose's clamp and the code's XOR agree");
                    assert_eq!(f.to_bits() & 0x807f_ffff, h & 0x807f_ffff, "sign and mantissa kept");
                }
            }
        }
    }

    #[test]
    fn manifest_attributes_and_channels() {
        let mut m = Manifest::new();
        let bunny = m.insert("bunny");
        m.insert("default");
        m.insert("quote\"back\\slash");
        assert_eq!(m.insert("bunny"), bunny);
        assert_eq!(m.len(), 3);
        let json = m.to_json();
        assert!(json.starts_with("{\"bunny\":\"13851a76\",\"default\":\"42c9679f\""), "{json}");
        let back = Manifest::from_json(&json).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.names_of(bunny), vec!["bunny"]);
        assert!(Manifest::from_json("[1]").is_err());
        assert!(Manifest::from_json("{\"a\":\"123\"}").is_err());

        let attrs = header_attributes("CryptoObject", &m);
        let keys: Vec<&str> = attrs.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(
            keys,
            [
                "cryptomatte/3ae39a5/name",
                "cryptomatte/3ae39a5/hash",
                "cryptomatte/3ae39a5/conversion",
                "cryptomatte/3ae39a5/manifest"
            ]
        );
        assert_eq!(attrs[0].1, "CryptoObject");
        assert_eq!(attrs[1].1, "MurmurHash3_32");
        assert_eq!(attrs[2].1, "uint32_to_float32");
        assert_eq!(attrs[3].1, json);

        let ch = channel_names("CryptoObject", DEFAULT_RANKS);
        assert_eq!(ch.len(), 12);
        assert_eq!(&ch[..5], ["CryptoObject00.R", "CryptoObject00.G", "CryptoObject00.B", "CryptoObject00.A", "CryptoObject01.R"]);
        assert_eq!(ch[11], "CryptoObject02.A");
        assert_eq!(channel_names("CryptoMaterial", 3).len(), 8);
        assert!(check_type_name("CryptoObject").is_ok());
        assert!(check_type_name("Crypto.Object").is_err());
        assert!(check_type_name("").is_err());
        assert!(check_type_name("has space").is_err());
    }

    #[test]
    fn ranking_sorts_by_coverage_and_sums_to_alpha() {
        let (a, b, c) = (CryptoId::of_name("a"), CryptoId::of_name("b"), CryptoId::of_name("c"));
        let mut p = PixelCoverage::new();
        // Three samples of filter weight 0.5, 0.3, 0.2 (total 1.0); background in part.
        p.add(a, 0.5 * 0.25);
        p.add(b, 0.5 * 0.75);
        p.add(a, 0.3 * 1.0);
        p.add(c, 0.2 * 0.5);
        let r = p.ranked(1.0, 4);
        assert_eq!(r[0], (a.0, (0.125 + 0.3) as f32));
        assert_eq!(r[1], (b.0, 0.375));
        assert_eq!(r[2], (c.0, 0.1));
        assert_eq!(r[3], (0.0, 0.0));
        let alpha = 0.5 + 0.3 + 0.2 * 0.5;
        let sum: f32 = r.iter().map(|x| x.1).sum();
        assert!((sum - alpha as f32).abs() < 1e-6);
        // Fewer ranks than objects: the smallest goes.
        assert_eq!(p.ranked(1.0, 2).len(), 2);
        // Order of arrival does not matter, ties break by ID bits.
        let mut q = PixelCoverage::new();
        q.add(c, 0.25);
        q.add(a, 0.25);
        let mut q2 = PixelCoverage::new();
        q2.add(a, 0.25);
        q2.add(c, 0.25);
        assert_eq!(q.ranked(0.5, 2), q2.ranked(0.5, 2));
        // Channel layout and decoding a matte back.
        let v = p.channel_values(1.0, 3);
        assert_eq!(v.len(), 8);
        assert_eq!((v[0], v[2], v[4]), (a.0, b.0, c.0));
        assert_eq!((v[6], v[7]), (0.0, 0.0));
        assert_eq!(matte(&v, a), (0.125 + 0.3) as f32);
        assert_eq!(matte(&v, b), 0.375);
        assert_eq!(matte(&v, CryptoId::of_name("absent")), 0.0);
        // A pixel nothing covers.
        assert_eq!(PixelCoverage::new().channel_values(1.0, 2), vec![0.0; 4]);
        assert_eq!(p.ranked(0.0, 1), vec![(0.0, 0.0)]);
        let mut m = PixelCoverage::new();
        m.merge(&p);
        m.merge(&p);
        assert_eq!(m.ranked(2.0, 3), p.ranked(1.0, 3));
    }
}
