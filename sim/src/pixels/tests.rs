use super::*;
use crate::Plant;
use dom_proto::wire::Message;

const SCENARIO: &str = r#"
name = "pixels-test"
[workspace]
width = 320
height = 240
[[obstacles]]
name = "E1"
polygon = [[250, 0], [300, 0], [300, 60], [250, 60]]
[object]
kind = "sheet"
origin = [60, 100]
size = [100, 60]
[[object.grasps]]
arm = "left"
at = [100, 30]
[[object.feedback]]
id = "s1"
at = [10, 10]
"#;

fn scenario() -> Scenario {
    Scenario::from_toml_str(SCENARIO).expect("test scenario is valid")
}

fn plant(seed: u64, opts: RenderOptions) -> Plant {
    let s = scenario();
    Plant::new(&s, seed)
        .unwrap()
        .with_pixels(Renderer::new(&s, seed, opts))
}

fn px(img: &CameraImage, x: u32, y: u32) -> [u8; 3] {
    img.rgb(x, y).unwrap()
}

#[test]
fn a_clean_frame_shows_table_obstacle_object_and_gripper() {
    let p = plant(1, RenderOptions::clean());
    let img = p.image().unwrap();
    img.validate().unwrap();
    assert_eq!((img.width, img.height, img.step), (320, 240, 960));
    assert_eq!((img.seq, img.stamp_ns), (0, 0));
    assert_eq!(px(img, 5, 5), TABLE_RGB);
    assert_eq!(px(img, 275, 30), OBSTACLE_RGB);
    // the object: the print keeps its hue (blue dominant), brightness varies
    let mut lum = Vec::new();
    for y in 105..155 {
        for x in 65..140 {
            let [r, g, b] = px(img, x, y);
            assert!(b > g && g > r, "({x},{y}) = {r},{g},{b}");
            lum.push(b as f64);
        }
    }
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let var = lum.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / lum.len() as f64;
    assert!(
        var.sqrt() > 15.0,
        "the print has contrast: sd {}",
        var.sqrt()
    );
    // the left gripper holds the object at (160, 130): it covers the object there
    assert_eq!(px(img, 160, 130), GRIPPER_RGB);
}

#[test]
fn frames_are_deterministic_per_seed_and_noisy() {
    let a = plant(7, RenderOptions::default());
    let b = plant(7, RenderOptions::default());
    let c = plant(8, RenderOptions::default());
    assert_eq!(a.image(), b.image());
    assert_ne!(a.image().unwrap().data, c.image().unwrap().data);
    // noise on the table: about DEFAULT_NOISE_SIGMA per channel
    let img = a.image().unwrap();
    let vals: Vec<f64> = (0..40)
        .flat_map(|y| (0..40).map(move |x| (x, y)))
        .map(|(x, y)| px(img, x, y)[0] as f64)
        .collect();
    let m = vals.iter().sum::<f64>() / vals.len() as f64;
    let sd = (vals.iter().map(|v| (v - m).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
    assert!((m - TABLE_RGB[0] as f64).abs() < 1.0, "mean {m}");
    assert!((sd - DEFAULT_NOISE_SIGMA).abs() < 0.5, "sd {sd}");
}

#[test]
fn the_print_moves_with_the_material_and_frames_follow_the_camera() {
    use crate::ArmCommand;
    let mut p = plant(3, RenderOptions::clean());
    let first = p.image().unwrap().clone();
    // drag the sheet 0.04 m/s right (image x for the left arm's default yaw) for 0.5 s
    for k in 1..=12 {
        let cmd = ArmCommand {
            seq: k,
            stamp_ns: p.time_ns(),
            velocity_m_s: [0.04, 0.0],
        };
        p.command(ArmName::Left, cmd).unwrap();
        p.step(0.04).unwrap();
    }
    let img = p.image().unwrap();
    assert_eq!(img.seq, p.observe().seq);
    assert_eq!(img.stamp_ns, p.observe().stamp_ns);
    assert!(img.seq > first.seq);
    // the left edge left x = 62: table there now
    assert_eq!(px(img, 62, 130), TABLE_RGB);
    assert_ne!(px(&first, 62, 130), TABLE_RGB);
}

#[test]
fn lighting_drift_and_step_scale_the_picture() {
    let o = RenderOptions {
        light_step: Some((1.0, 1.5)),
        ..RenderOptions::clean()
    };
    assert_eq!(o.light_gain(0.5), 1.0);
    assert_eq!(o.light_gain(2.0), 1.5);
    let d = RenderOptions::default();
    let g = d.light_gain(DEFAULT_DRIFT_PERIOD_S / 4.0);
    assert!((g - (1.0 + DEFAULT_DRIFT_AMPLITUDE)).abs() < 1e-9);
    let mut p = plant(1, o);
    p.step(1.2).unwrap();
    let [r, _, _] = px(p.image().unwrap(), 5, 5);
    assert_eq!(r, ((TABLE_RGB[0] as i32 * 384) >> 8).min(255) as u8);
}

#[test]
fn blur_smooths_edges_and_keeps_flat_areas() {
    let o = RenderOptions {
        blur: true,
        ..RenderOptions::clean()
    };
    let p = plant(1, o);
    let img = p.image().unwrap();
    assert_eq!(px(img, 5, 5), TABLE_RGB);
    // the obstacle's left edge (x = 250) is now a ramp
    let [a, _, _] = px(img, 249, 30);
    assert!(a < TABLE_RGB[0] && a > OBSTACLE_RGB[0], "{a}");
}

#[test]
fn a_cable_is_drawn_as_a_printed_band() {
    let s = Scenario::from_toml_str(
        r#"
name = "cable"
[workspace]
width = 200
height = 100
[object]
kind = "cable"
origin = [20, 45]
size = [150, 8]
[[object.grasps]]
arm = "left"
at = [150, 4]
[[object.feedback]]
id = "a"
at = [0, 4]
"#,
    )
    .unwrap();
    let p = Plant::new(&s, 1)
        .unwrap()
        .with_pixels(Renderer::new(&s, 1, RenderOptions::clean()));
    let img = p.image().unwrap();
    let [r, g, b] = px(img, 100, 49);
    assert!(b > g && g > r);
    assert_eq!(px(img, 100, 40), TABLE_RGB);
    assert_eq!(px(img, 100, 58), TABLE_RGB);
}
