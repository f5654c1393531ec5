//! Worlds that ship with the crate (the files in `crates/sim/worlds/`).

use crate::world::{World, WorldError};

const BUNDLED: &[(&str, &str)] = &[
    ("room", include_str!("../worlds/room.toml")),
    ("corridor", include_str!("../worlds/corridor.toml")),
    ("blank-wall", include_str!("../worlds/blank-wall.toml")),
    ("stripes", include_str!("../worlds/stripes.toml")),
    ("pole", include_str!("../worlds/pole.toml")),
    ("mismatch", include_str!("../worlds/mismatch.toml")),
    ("dead-end", include_str!("../worlds/dead-end.toml")),
    ("office", include_str!("../worlds/office.toml")),
    ("kitchen", include_str!("../worlds/kitchen.toml")),
    ("white-room", include_str!("../worlds/white-room.toml")),
    ("plain-floor", include_str!("../worlds/plain-floor.toml")),
    ("dim-room", include_str!("../worlds/dim-room.toml")),
    ("dim-white", include_str!("../worlds/dim-white.toml")),
    ("doorway", include_str!("../worlds/doorway.toml")),
    (
        "white-on-white",
        include_str!("../worlds/white-on-white.toml"),
    ),
];

/// Every bundled world as `(name, TOML text)`.
pub fn bundled() -> &'static [(&'static str, &'static str)] {
    BUNDLED
}

/// The bundled world's names.
pub fn names() -> impl Iterator<Item = &'static str> {
    BUNDLED.iter().map(|(n, _)| *n)
}

/// Parses the bundled world `name` (errors name it `worlds/NAME.toml`); `None` if there is
/// no such world.
pub fn load(name: &str) -> Option<Result<World, WorldError>> {
    BUNDLED.iter().find(|(n, _)| *n == name).map(|(n, text)| {
        World::parse(&format!("worlds/{n}.toml"), text).map(|mut w| {
            w.name = (*n).to_string();
            w
        })
    })
}
