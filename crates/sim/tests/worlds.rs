mod common;

use sim::{SimConfig, Simulation, World};

fn err(text: &str) -> String {
    World::parse("worlds/foo.toml", text)
        .unwrap_err()
        .to_string()
}

#[test]
fn every_bundled_world_parses_and_starts() {
    let names: Vec<&str> = sim::worlds::names().collect();
    for want in [
        "room",
        "corridor",
        "blank-wall",
        "stripes",
        "pole",
        "mismatch",
        "dead-end",
        "office",
        "kitchen",
        "white-room",
        "plain-floor",
        "dim-room",
        "dim-white",
        "doorway",
        "white-on-white",
    ] {
        assert!(names.contains(&want), "{want} missing");
    }
    for (name, _) in sim::worlds::bundled() {
        let w = sim::worlds::load(name)
            .unwrap()
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(w.name, *name);
        assert!(!w.description.is_empty() && !w.description.contains('\n'));
        Simulation::new(&w, SimConfig::default()).unwrap_or_else(|e| panic!("{e}"));
        // Enclosed: rays in every direction from the start hit something within 10 m.
        let e = w.extent();
        assert!(
            e.max[0] - e.min[0] <= 10.0 && e.max[1] - e.min[1] <= 10.0,
            "{name}"
        );
        for k in 0..72 {
            let a = k as f64 * 5f64.to_radians();
            let mut t = 0.0;
            let mut hit = false;
            while t < 10.0 {
                t += 0.01;
                if w.distance([w.start.x + t * a.cos(), w.start.y + t * a.sin()]) < 0.0 {
                    hit = true;
                    break;
                }
            }
            assert!(
                hit || w.bounds.is_some(),
                "{name}: open towards {} deg",
                k * 5
            );
        }
    }
    assert!(sim::worlds::load("nowhere").is_none());
    let m = sim::worlds::load("mismatch").unwrap().unwrap();
    assert_eq!((m.cameras.right_gain, m.cameras.right_offset), (0.7, 25.0));
}

#[test]
fn syntax_errors_name_file_and_line() {
    let e = err("description = \"x\"\n\n[[wall]]\nfrom = [0, 0]\nto = [1, 0]\nheight = = 1\n");
    assert!(e.starts_with("worlds/foo.toml:6: "), "{e}");
    assert!(!e.contains('\n'), "{e}");
    let e = err("description = \"x\"\n[start]\nx = 1\ny = 0\nheadin_deg = 3\n");
    assert!(e.starts_with("worlds/foo.toml:5: "), "{e}");
    assert!(e.contains("headin_deg"), "{e}");
    let e = err("[[box]]\ncenter = [0, 0]\nsize = [1, 1]\nheight = \"tall\"\n");
    assert!(e.starts_with("worlds/foo.toml:4: "), "{e}");
}

#[test]
fn semantic_errors_name_file_and_line() {
    let e =
        err("description = \"x\"\n\n[[cylinder]]\ncenter = [1, 2]\nradius = -0.1\nheight = 1\n");
    assert_eq!(
        e,
        "worlds/foo.toml:5: cylinder radius must be positive, got -0.1"
    );
    let e = err("[[box]]\ncenter = [0, 0]\nsize = [1, -1]\nheight = 1\n");
    assert_eq!(
        e,
        "worlds/foo.toml:3: box size must be positive, got [1.0, -1.0]"
    );
    let e = err(
        "[[wall]]\nfrom = [0, 0]\nto = [1, 0]\nheight = 1\n\n[[wall]]\nfrom = [0, 0]\nto = [1, 0]\nheight = 0\n",
    );
    assert_eq!(e, "worlds/foo.toml:9: wall height must be positive, got 0");
    let e = err("[[wall]]\nfrom = [0, 0]\nto = [1, 0]\ntexture = { kind = \"marble\" }\n");
    assert!(
        e.starts_with("worlds/foo.toml:4: wall: unknown texture kind \"marble\""),
        "{e}"
    );
    let e = err(
        "[[wall]]\nfrom = [0, 0]\nto = [1, 0]\n\n[wall.texture]\nkind = \"stripes\"\nperiod = 0.1\norientation = \"diagonal\"\n",
    );
    assert!(
        e.starts_with("worlds/foo.toml:8: wall stripe orientation"),
        "{e}"
    );
    let e = err("[floor]\nkind = \"noise\"\nscale = 0.1\ncontrast = 2\n");
    assert_eq!(
        e,
        "worlds/foo.toml:4: floor contrast must be between 0 and 1, got 2"
    );
    let e = err("[cameras]\nright_gain = 0\n");
    assert_eq!(
        e,
        "worlds/foo.toml:2: cameras right_gain must be positive, got 0"
    );
    let e = err("[bounds]\nmin = [0, 0]\nmax = [1, 1]\n\n[start]\nx = 3\ny = 0\n");
    assert!(e.starts_with("worlds/foo.toml:"), "{e}");
    assert!(e.contains("outside the bounds"), "{e}");
}

#[test]
fn the_example_in_worlds_md_parses() {
    let doc = include_str!("../WORLDS.md");
    let start = doc.find("## Example").unwrap();
    let block = &doc[start..];
    let open = block.find("```toml\n").unwrap() + "```toml\n".len();
    let close = open + block[open..].find("```").unwrap();
    let w = World::parse("WORLDS.md", &block[open..close]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((w.walls.len(), w.boxes.len(), w.cylinders.len()), (4, 1, 1));
    Simulation::new(&w, SimConfig::default()).unwrap();
    let e = err("[[wall]]\nfrom = [0, 0]\nto = [1, 0]\nheigth = 1\n");
    assert!(
        e.starts_with("worlds/foo.toml:4: unknown field `heigth`"),
        "{e}"
    );
}

#[test]
fn absurd_sizes_are_refused_with_the_limit() {
    let e = err("[[box]]\ncenter = [1e9, 0]\nsize = [1, 1]\nheight = 1\n");
    assert_eq!(
        e,
        "worlds/foo.toml:2: box center must be within 10000 m of the origin on each axis, got [1000000000.0, 0.0]"
    );
    let e = err("[[wall]]\nfrom = [0, 0]\nto = [1, 0]\nthickness = 2e4\n");
    assert_eq!(
        e,
        "worlds/foo.toml:4: wall thickness must be at most 10000 m, got 20000"
    );
    let e = err("[[box]]\ncenter = [0, 0]\nsize = [1, 1e300]\nheight = 1\n");
    assert_eq!(
        e,
        "worlds/foo.toml:3: box size must be at most 10000 m, got [1.0, 1e300]"
    );
    let e = err("[start]\nx = -1e5\ny = 0\n");
    assert_eq!(
        e,
        "worlds/foo.toml:2: start x must be within 10000 m of the origin, got -100000"
    );
    for bad in ["nan", "inf", "-inf"] {
        let e = err(&format!(
            "[[cylinder]]\ncenter = [0, {bad}]\nradius = 1\nheight = 1\n"
        ));
        assert!(
            e.starts_with("worlds/foo.toml:2: cylinder center must be finite"),
            "{e}"
        );
        let e = err(&format!(
            "[[cylinder]]\ncenter = [0, 0]\nradius = 1\nheight = {bad}\n"
        ));
        assert!(
            e.starts_with("worlds/foo.toml:4: cylinder height must be"),
            "{e}"
        );
    }
    // As wide as allowed, with two poles: the grid is sized from the count, so the
    // simulation stays small (mostly its frames).
    let w = World::parse(
        "wide.toml",
        "[[cylinder]]\ncenter = [-1e4, -1e4]\nradius = 0.1\nheight = 1\n\
         [[cylinder]]\ncenter = [1e4, 1e4]\nradius = 0.1\nheight = 1\n",
    )
    .unwrap();
    let bytes = Simulation::memory_estimate(&w, &SimConfig::default()).unwrap();
    assert!(bytes < 2_000_000, "{bytes}");
}

#[test]
fn too_many_objects_are_refused_naming_the_count_and_the_limit() {
    let n = World::MAX_OBJECTS + 1;
    let mut text = String::with_capacity(n * 48);
    for k in 0..n {
        text += &format!(
            "[[cylinder]]\ncenter = [{}, 0]\nradius = 0.1\nheight = 1\n",
            k % 100
        );
    }
    let e = err(&text);
    // The first object past the limit starts on line 4 * MAX_OBJECTS + 1.
    assert_eq!(
        e,
        format!(
            "worlds/foo.toml:{}: 100001 objects (walls, boxes and cylinders) are more than the limit of 100000",
            4 * World::MAX_OBJECTS + 1
        )
    );
    // At the limit the world parses.
    let at_limit = &text[..text.rfind("[[cylinder]]").unwrap()];
    assert_eq!(
        World::parse("w.toml", at_limit).unwrap().cylinders.len(),
        World::MAX_OBJECTS
    );
}
