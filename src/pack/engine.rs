//! The engine a bake targets (`--engine`): the packing it loads, the attribute names its loader
//! keeps and its limits (README "Engines", spec "Attribute limits"), and the warnings for an
//! asset that does not fit it. Pure, like the rest of [`crate::pack`].

use super::{set_index, Packing};

/// Who is to load the baked asset. It decides the default packing and which limits the bake
/// warns about; the extension does not record it (it describes the data, not a reader).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Engine {
    /// three.js with the GLTFLoader plugin of spec/…/three: both packings, every set.
    Three,
    /// Babylon.js with the glTF loader extension of spec/…/babylon: both packings, every set.
    Babylon,
    /// Bevy's stock `GltfPlugin`: `_SH_TRANSFER_k` registered with
    /// `add_custom_vertex_attribute`; only TEXCOORD_0..1.
    Bevy,
    /// Godot 4's stock glTF importer: TEXCOORD_0..7, no `_` attributes.
    Godot,
    /// Unity glTFast: TEXCOORD_0..7 (Unity's 8 UV channels), no `_` attributes.
    Gltfast,
    /// No engine in particular (the default): `"texcoord"` packing, the one every engine above
    /// loads (if only up to its own limit; `"custom"` is loaded by three of the five), and a
    /// warning naming each stock loader whose TEXCOORD limit a primitive passes.
    #[default]
    Any,
}

impl Engine {
    /// Every engine, in `--engine` order.
    pub const ALL: [Engine; 6] = [
        Engine::Three,
        Engine::Babylon,
        Engine::Bevy,
        Engine::Godot,
        Engine::Gltfast,
        Engine::Any,
    ];

    /// Name on the command line and in `--report` ("three", …, "any").
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Engine::Three => "three",
            Engine::Babylon => "babylon",
            Engine::Bevy => "bevy",
            Engine::Godot => "godot",
            Engine::Gltfast => "gltfast",
            Engine::Any => "any",
        }
    }

    /// The engine named `name` ([`Engine::name`]).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Engine> {
        Engine::ALL.into_iter().find(|e| e.name() == name)
    }

    /// The loader, as the warnings name it.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Engine::Three => "three.js with the spec/ plugin",
            Engine::Babylon => "Babylon.js with the spec/ extension",
            Engine::Bevy => "Bevy's stock GltfPlugin",
            Engine::Godot => "Godot 4's glTF importer",
            Engine::Gltfast => "Unity glTFast",
            Engine::Any => "any engine",
        }
    }

    /// The packing a bake for this engine uses unless told otherwise: `"custom"` for Bevy
    /// (its stock loader keeps only TEXCOORD_0..1), `"texcoord"` for the others.
    #[must_use]
    pub fn packing(self) -> Packing {
        match self {
            Engine::Bevy => Packing::Custom,
            _ => Packing::Texcoord,
        }
    }

    /// Which attributes of `packing` the engine's loader keeps, or `None` when it drops them
    /// all (Godot and glTFast ignore `_` attributes).
    #[must_use]
    pub fn loads(self, packing: Packing) -> Option<&'static str> {
        match (self, packing) {
            (Engine::Three, Packing::Texcoord) => {
                Some("every TEXCOORD_k (0..3 as uv..uv3, the plugin binds the rest)")
            }
            (Engine::Babylon, Packing::Texcoord) => {
                Some("every TEXCOORD_k (the extension reads past Babylon's TEXCOORD_0..5)")
            }
            (Engine::Three | Engine::Babylon, Packing::Custom) => {
                Some("every _SH_TRANSFER_k the extension lists")
            }
            (Engine::Bevy, Packing::Texcoord) => Some("TEXCOORD_0..1 (ATTRIBUTE_UV_0, _1)"),
            (Engine::Bevy, Packing::Custom) => {
                Some("each _SH_TRANSFER_k registered with add_custom_vertex_attribute")
            }
            (Engine::Godot, Packing::Texcoord) => Some("TEXCOORD_0..7 (UV, UV2, CUSTOM0..2)"),
            (Engine::Gltfast, Packing::Texcoord) => Some("TEXCOORD_0..7 (Unity's 8 UV channels)"),
            (Engine::Godot | Engine::Gltfast, Packing::Custom) => None,
            (Engine::Any, Packing::Texcoord) => {
                Some("TEXCOORD_k, which every engine loads up to its own limit")
            }
            (Engine::Any, Packing::Custom) => {
                Some("_SH_TRANSFER_k, which three.js, Babylon.js and Bevy load")
            }
        }
    }

    /// Highest TEXCOORD index the engine keeps (inclusive), the primitive's own sets
    /// included; `None` when it keeps every set (three.js and Babylon.js through the spec/
    /// integrations) and for [`Engine::Any`], which checks every stock loader
    /// ([`STOCK_TEXCOORD_LIMITS`]).
    #[must_use]
    pub fn texcoord_limit(self) -> Option<usize> {
        match self {
            Engine::Bevy => Some(1),
            Engine::Godot | Engine::Gltfast => Some(7),
            Engine::Three | Engine::Babylon | Engine::Any => None,
        }
    }
}

/// Highest TEXCOORD set index each stock loader reads (inclusive): what [`Engine::Any`] warns
/// about.
pub(super) const STOCK_TEXCOORD_LIMITS: [(&str, usize); 5] = [
    ("Bevy/Filament", 1),
    ("three.js", 3),
    ("Babylon.js", 5),
    ("Godot", 7),
    ("Unity glTFast", 7),
];

/// One primitive whose TEXCOORD sets pass the chosen engine's limit ([`Engine::texcoord_limit`]).
/// The primitives of a bake share one warning ([`Overflow::warning`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Overflow {
    pub engine: Engine,
    /// Bands and channels (1, or 3 for RGB transfer) of the coefficients.
    pub bands: usize,
    pub channels: usize,
    /// The primitive's own TEXCOORD sets: the coefficients start at TEXCOORD_{own_sets}.
    pub own_sets: usize,
    /// Highest TEXCOORD index of the coefficients.
    pub highest: usize,
}

/// TEXCOORD sets of `channels`·`bands`² coefficients.
fn sets(bands: usize, channels: usize) -> usize {
    Packing::Texcoord.attribute_count(channels * bands * bands)
}

/// "1 set", "5 sets".
fn count(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// The most bands (≤ `bands`) whose `channels`·n² coefficients fit in `room` TEXCOORD sets.
fn bands_within(room: usize, bands: usize, channels: usize) -> Option<usize> {
    (1..=bands).rev().find(|&n| sets(n, channels) <= room)
}

impl Overflow {
    /// The overflow of a primitive packed as `packing` into `names` after its own attributes
    /// `existing`, or `None` when it fits `engine`.
    #[must_use]
    pub fn of<S: AsRef<str>>(
        engine: Engine,
        packing: Packing,
        bands: usize,
        channels: usize,
        names: &[String],
        existing: &[S],
    ) -> Option<Overflow> {
        let limit = engine.texcoord_limit()?;
        if packing != Packing::Texcoord {
            return None;
        }
        let highest = names
            .iter()
            .filter_map(|n| set_index(n, "TEXCOORD_"))
            .max()?;
        let own_sets = existing
            .iter()
            .filter_map(|a| set_index(a.as_ref(), "TEXCOORD_"))
            .max()
            .map_or(0, |k| k + 1);
        (highest > limit).then_some(Overflow {
            engine,
            bands,
            channels,
            own_sets,
            highest,
        })
    }

    /// One warning for every overflowing primitive of a bake (which share engine, bands and
    /// channels): what the engine keeps, what the coefficients need with the most own sets
    /// any of them has, and what would fit all of them — fewer bands, one-channel transfer,
    /// another packing. `None` for no primitives.
    #[must_use]
    pub fn warning(all: &[Overflow]) -> Option<String> {
        let first = all.first()?;
        let (engine, bands, ch) = (first.engine, first.bands, first.channels);
        let limit = engine.texcoord_limit()?;
        let own = all.iter().map(|o| o.own_sets).max().unwrap_or(0);
        let highest = all.iter().map(|o| o.highest).max().unwrap_or(0);
        let room = (limit + 1).saturating_sub(own);
        let mut fits = Vec::new();
        if let Some(n) = bands_within(room, bands.saturating_sub(1), ch) {
            fits.push(format!("--bands {n} ({})", count(sets(n, ch), "set")));
        }
        if ch > 1 {
            if let Some(n) = bands_within(room, bands, 1) {
                fits.push(format!(
                    "one-channel transfer at {n} bands ({}; --transfer shadowed, or grey \
                     materials)",
                    count(sets(n, 1), "set")
                ));
            }
        }
        if engine.loads(Packing::Custom).is_some() {
            fits.push(format!(
                "--pack custom ({})",
                count(
                    Packing::Custom.attribute_count(ch * bands * bands),
                    "attribute"
                )
            ));
        }
        let fits = if fits.is_empty() {
            format!("nothing fits after {own} own sets; the engine drops the coefficients")
        } else {
            format!("fits: {}", fits.join(", or "))
        };
        Some(format!(
            "--engine {}: {} loads TEXCOORD_0..{limit} only, the primitive's own sets included; \
             {bands}-band{} transfer takes {} after {}, up to TEXCOORD_{highest}; {fits}",
            engine.name(),
            engine.label(),
            if ch == 3 { " RGB" } else { "" },
            count(sets(bands, ch), "set"),
            count(own, "own set"),
        ))
    }
}

/// The warning for a packing `engine` drops entirely (an explicit `--pack custom` with Godot
/// or glTFast), or `None`.
#[must_use]
pub fn packing_warning(engine: Engine, packing: Packing) -> Option<String> {
    if engine.loads(packing).is_some() {
        return None;
    }
    let default = engine.packing();
    Some(format!(
        "--engine {}: {} loads no {}k attributes, so it drops the {} packing's coefficients; \
         --pack {} (the --engine {} default) loads as {}",
        engine.name(),
        engine.label(),
        packing.prefix(),
        packing.name(),
        default.name(),
        engine.name(),
        engine.loads(default).unwrap_or("nothing"),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(packing: Packing, coeffs: usize, existing: &[&str]) -> Vec<String> {
        super::super::attribute_names(packing, coeffs, existing)
    }

    #[test]
    fn names_round_trip_and_packings_follow_the_engines_table() {
        for e in Engine::ALL {
            assert_eq!(Engine::from_name(e.name()), Some(e));
            assert!(
                e.loads(e.packing()).is_some(),
                "{e:?} loads its own packing"
            );
        }
        assert_eq!(Engine::from_name("unreal"), None);
        assert_eq!(Engine::default(), Engine::Any);
        assert_eq!(Engine::Bevy.packing(), Packing::Custom);
        for e in [
            Engine::Three,
            Engine::Babylon,
            Engine::Godot,
            Engine::Gltfast,
        ] {
            assert_eq!(e.packing(), Packing::Texcoord);
        }
        assert!(packing_warning(Engine::Godot, Packing::Custom).is_some());
        assert!(packing_warning(Engine::Gltfast, Packing::Custom).is_some());
        assert!(packing_warning(Engine::Bevy, Packing::Texcoord).is_none());
        assert!(packing_warning(Engine::Any, Packing::Custom).is_none());
    }

    #[test]
    fn overflow_counts_the_primitives_own_sets() {
        let own = ["POSITION", "TEXCOORD_0", "TEXCOORD_1"];
        // 4 bands mono: 8 sets. Alone TEXCOORD_0..7 fits Godot; after 2 own sets it does not.
        let n = names(Packing::Texcoord, 16, &["POSITION"]);
        assert_eq!(
            Overflow::of(Engine::Godot, Packing::Texcoord, 4, 1, &n, &["POSITION"]),
            None
        );
        let n = names(Packing::Texcoord, 16, &own);
        let o = Overflow::of(Engine::Godot, Packing::Texcoord, 4, 1, &n, &own).unwrap();
        assert_eq!((o.own_sets, o.highest), (2, 9));
        // three.js and Babylon.js (through spec/) read every set; custom packing has no sets.
        for e in [Engine::Three, Engine::Babylon, Engine::Any] {
            assert_eq!(Overflow::of(e, Packing::Texcoord, 4, 1, &n, &own), None);
        }
        let c = names(Packing::Custom, 16, &own);
        assert_eq!(
            Overflow::of(Engine::Bevy, Packing::Custom, 4, 1, &c, &own),
            None
        );
    }

    #[test]
    fn the_warning_says_what_would_fit_the_worst_primitive() {
        // 3-band RGB: 27 coefficients, 14 sets.
        let o = |own_sets, highest| Overflow {
            engine: Engine::Godot,
            bands: 3,
            channels: 3,
            own_sets,
            highest,
        };
        let w = Overflow::warning(&[o(0, 13), o(1, 14)]).unwrap();
        // After 1 own set 7 sets are left: 2-band RGB (6 sets) or 3-band mono (5 sets) fit.
        assert!(
            w.starts_with("--engine godot: Godot 4's glTF importer"),
            "{w}"
        );
        assert!(w.contains("3-band RGB transfer takes 14 sets after 1 own set, up to TEXCOORD_14"));
        assert!(w.contains("--bands 2 (6 sets)"), "{w}");
        assert!(w.contains("one-channel transfer at 3 bands (5 sets"), "{w}");
        assert!(
            !w.contains("--pack custom"),
            "Godot loads no custom attributes: {w}"
        );
        // Bevy: --pack custom is what fits.
        let b = Overflow {
            engine: Engine::Bevy,
            channels: 1,
            ..o(0, 4)
        };
        let w = Overflow::warning(&[b]).unwrap();
        assert!(w.contains("--bands 2 (2 sets)") && w.contains("--pack custom (3 attributes)"));
        // No room left at all.
        let w = Overflow::warning(&[o(8, 21)]).unwrap();
        assert!(w.contains("nothing fits after 8 own sets"), "{w}");
        assert_eq!(Overflow::warning(&[]), None);
    }
}
