//! Scene files: parsing, validation with the field named, and round trips.

use std::path::Path;

use clf::scene::{Lighting, SceneSpec};

#[test]
fn full_scene_parses() {
    let text = r#"
lighting = "night"
start_theta = [0.0, -1.5, 1.5, -1.5, -1.5, 0.0]
cube_edge = 0.04
[[cubes]]
position = [0.4, -0.2]
yaw_deg = 90.0
[[cubes]]
position = [0.5, 0.3]
"#;
    let s = SceneSpec::from_toml_str(text, Path::new("s.toml")).unwrap();
    assert_eq!(s.lighting, Some(Lighting::Night));
    let cubes = s.cubes();
    assert_eq!(cubes.len(), 2);
    assert!((cubes[0].yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert_eq!(cubes[1].yaw, 0.0);
    assert_eq!(cubes[0].edge, 0.04);
    assert_eq!(s.start_theta().unwrap()[1], -1.5);
}

#[test]
fn round_trip_through_toml() {
    let text = "[[cubes]]\nposition = [0.4, -0.2]\nyaw_deg = 12.5\n";
    let s = SceneSpec::from_toml_str(text, Path::new("a.toml")).unwrap();
    let back = SceneSpec::from_toml_str(&s.to_toml_string(), Path::new("b.toml")).unwrap();
    assert_eq!(s, back);
}

#[test]
fn errors_name_the_file_and_field() {
    let e = SceneSpec::from_toml_str("lighting = \"dusk\"\n", Path::new("l.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("l.toml:") && e.contains("dusk"), "{e}");
    let e = SceneSpec::from_toml_str("start_theta = [0, 0, 0]\n", Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("start_theta"), "{e}");
    let e = SceneSpec::from_toml_str("cube_edge = -1.0\n", Path::new("e.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cube_edge"), "{e}");
    let e = SceneSpec::from_toml_str("[[cubes]]\nposition = [nan, 0.1]\n", Path::new("n.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cubes[0].position[0]"), "{e}");
    let e = SceneSpec::from_file("/no/such/scene.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("/no/such/scene.toml"), "{e}");
}

#[test]
fn arrays_longer_than_their_field_are_refused_not_truncated() {
    use std::path::Path;
    let scene = |text: &str| {
        clf::scene::SceneSpec::from_toml_str(text, Path::new("s.toml"))
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    let e = scene("[[cubes]]\nposition = [0.4, 0, 0.3, 9, 9]\n");
    assert!(
        e.contains("position") && e.contains("got 5 values, need exactly 2"),
        "{e}"
    );
    let e = scene("start_theta = [0, 0, 0, 0, 0, 0, 0]\n[[cubes]]\nposition = [0.4, 0]\n");
    assert!(
        e.contains("start_theta") && e.contains("got 7 values"),
        "{e}"
    );
    let e = scene("cube_color = [1, 0, 0, 1]\n[[cubes]]\nposition = [0.4, 0]\n");
    assert!(
        e.contains("cube_color") && e.contains("need exactly 3"),
        "{e}"
    );
    // Exactly as long: read, and written back the same.
    let ok = clf::scene::SceneSpec::from_toml_str(
        "start_theta = [0, -1.5, 1.5, -1.5, -1.5, 0]\ncube_color = [1, 0, 0]\n[[cubes]]\nposition = [0.4, 0.1]\n",
        Path::new("s.toml"),
    )
    .unwrap();
    assert_eq!(ok.cubes[0].position, [0.4, 0.1]);
    let again =
        clf::scene::SceneSpec::from_toml_str(&ok.to_toml_string(), Path::new("s.toml")).unwrap();
    assert_eq!(again, ok);
    // The sim config and the network's head.
    let e = clf::io::parse_toml::<clf::render::SimConfig>(
        "[camera]\nwidth = 1280\nheight = 768\nvfov_deg = 45\nposition = [1.7, 0, 0.85, 1]\nheading_deg = 180\npitch_deg = 21\n",
        Path::new("sim.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("position") && e.contains("got 4 values"), "{e}");
    let e = clf::io::parse_toml::<clf::net::ModelConfig>(
        "hidden = [128, 64, 32]\n",
        Path::new("m.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("hidden") && e.contains("need exactly 2"), "{e}");
}
