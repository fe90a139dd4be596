//! Built-in scenes: the lab room (after the thesis's Fig. 3.4 panorama), a museum hall for
//! the 3DoF+ camera rigs and a planar test scene.

use super::scene::{Object, Rgb, Scene, Shape};
use super::texture::Texture;
use glam::{DQuat, DVec3};

/// A point in metres, rounded to 0.1 mm (see [`round_mm`]).
fn v(x: f64, y: f64, z: f64) -> DVec3 {
    round_mm(DVec3::new(x, y, z))
}

/// Rounds computed coordinates to 0.1 mm, so that the scene's JSON holds short decimals that
/// parse back to the same `f64`.
fn round_mm(p: DVec3) -> DVec3 {
    (p * 1e4).round() / 1e4
}

fn obj(name: &str, shape: Shape, texture: Texture) -> Object {
    Object {
        name: name.into(),
        shape,
        texture,
    }
}

fn wall(point: DVec3, normal: DVec3, u_axis: DVec3) -> Shape {
    Shape::Plane {
        point,
        normal,
        u_axis,
        half_extents: None,
    }
}

fn rect(point: DVec3, normal: DVec3, u_axis: DVec3, a: f64, b: f64) -> Shape {
    Shape::Plane {
        point,
        normal,
        u_axis,
        half_extents: Some([a, b]),
    }
}

fn cuboid(centre: DVec3, half: DVec3, yaw_deg: f64) -> Shape {
    Shape::Box {
        centre,
        half_size: half,
        yaw_deg,
    }
}

fn ball(centre: DVec3, radius: f64) -> Shape {
    Shape::Sphere { centre, radius }
}

fn detailed(size_m: f64, a: Rgb, b: Rgb, line: Rgb, seed: u32) -> Texture {
    Texture::Detailed {
        size_m,
        a,
        b,
        line,
        seed,
    }
}

fn noisy(base: Texture, scale_m: f64, lo: f32, seed: u32) -> Texture {
    Texture::Multiply {
        a: Box::new(base),
        b: Box::new(Texture::Noise {
            scale_m,
            octaves: 4,
            a: [lo; 3],
            b: [1.0; 3],
            seed,
        }),
    }
}

fn stripes(width_m: f64, angle_deg: f64, a: Rgb, b: Rgb) -> Texture {
    Texture::Stripes {
        width_m,
        angle_deg,
        a,
        b,
    }
}

fn grid(spacing_m: f64, line_m: f64, line: Rgb, base: Texture) -> Texture {
    Texture::Grid {
        spacing_m,
        line_m,
        line,
        base: Box::new(base),
    }
}

fn checker(size_m: f64, a: Rgb, b: Rgb) -> Texture {
    Texture::Checker { size_m, a, b }
}

/// Floor height below the eye (metres, `y`).
pub(crate) const LAB_FLOOR_Y: f64 = -1.4;
/// Ceiling height above the eye (metres, `y`).
pub(crate) const LAB_CEILING_Y: f64 = 1.5;
/// Left wall `x` (metres).
pub(crate) const LAB_LEFT_X: f64 = -3.1;
/// Right wall `x` (metres).
pub(crate) const LAB_RIGHT_X: f64 = 4.2;
/// Front wall `z` (metres, straight ahead is `-z`).
pub(crate) const LAB_FRONT_Z: f64 = -4.6;
/// Back wall `z` (metres).
pub(crate) const LAB_BACK_Z: f64 = 3.4;

impl Scene {
    /// Names accepted by [`Scene::by_name`].
    pub fn builtin_names() -> &'static [&'static str] {
        &["lab", "planes", "museum"]
    }

    /// A built-in scene by name (see [`Scene::builtin_names`]).
    pub fn by_name(name: &str) -> Option<Scene> {
        match name {
            "lab" => Some(Self::lab()),
            "planes" => Some(Self::planes()),
            "museum" => Some(Self::museum()),
            _ => None,
        }
    }

    /// A closed lab room around the viewer at the origin, after the thesis's Fig. 3.4 panorama.
    ///
    /// Room: floor 1.4 m below the eye, ceiling 1.5 m above, walls at 3.1 m (left, `-x`), 4.2 m
    /// (right), 4.6 m (front, `-z`) and 3.4 m (behind), each with its own detailed texture, with a
    /// whiteboard, posters, a notice board and a door on the walls, a rug and two ceiling lights.
    /// Furniture at many depths (nearest surface from the eye): a ball on the table (~0.85 m),
    /// the table and a hanging lamp (~0.9-1.5 m), a plant (~1.1 m), a chair behind (~1.3 m),
    /// a pillar (~1.75 m), a big ball behind-left (~2.0 m), a shelf with a globe (~2.3 m), a
    /// crate (~2.4 m), a cabinet behind-right (~2.8 m), a printer (~3.2 m). Every ray from near
    /// the origin hits something (the six walls are infinite planes).
    pub fn lab() -> Scene {
        let white = [0.93, 0.93, 0.9];
        let dark = [0.12, 0.12, 0.14];
        let mut objects = vec![
            // The room.
            obj(
                "floor",
                wall(v(0.17, LAB_FLOOR_Y, 0.29), DVec3::Y, DVec3::X),
                grid(
                    0.5,
                    0.012,
                    [0.2, 0.15, 0.1],
                    noisy(
                        stripes(0.125, 0.0, [0.62, 0.45, 0.3], [0.55, 0.38, 0.24]),
                        0.09,
                        0.65,
                        11,
                    ),
                ),
            ),
            obj(
                "ceiling",
                wall(v(0.11, LAB_CEILING_Y, -0.23), DVec3::NEG_Y, DVec3::X),
                grid(
                    0.6,
                    0.02,
                    [0.55, 0.55, 0.58],
                    Texture::Noise {
                        scale_m: 0.05,
                        octaves: 3,
                        a: [0.78, 0.78, 0.76],
                        b: [0.95, 0.95, 0.93],
                        seed: 12,
                    },
                ),
            ),
            obj(
                "front wall",
                wall(v(0.21, 0.07, LAB_FRONT_Z), DVec3::Z, DVec3::X),
                detailed(
                    0.4,
                    [0.55, 0.65, 0.8],
                    [0.42, 0.5, 0.68],
                    [0.25, 0.3, 0.45],
                    13,
                ),
            ),
            obj(
                "back wall",
                wall(v(-0.13, 0.11, LAB_BACK_Z), DVec3::NEG_Z, DVec3::NEG_X),
                detailed(
                    0.3,
                    [0.6, 0.75, 0.55],
                    [0.45, 0.6, 0.42],
                    [0.2, 0.35, 0.2],
                    14,
                ),
            ),
            obj(
                "left wall",
                wall(v(LAB_LEFT_X, 0.05, 0.19), DVec3::X, DVec3::NEG_Z),
                noisy(
                    stripes(0.1, 0.0, [0.85, 0.8, 0.65], [0.75, 0.45, 0.4]),
                    0.15,
                    0.6,
                    15,
                ),
            ),
            obj(
                "right wall",
                wall(v(LAB_RIGHT_X, -0.09, 0.31), DVec3::NEG_X, DVec3::Z),
                grid(
                    0.25,
                    0.015,
                    [0.8, 0.78, 0.74],
                    Texture::Noise {
                        scale_m: 0.12,
                        octaves: 5,
                        a: [0.5, 0.22, 0.15],
                        b: [0.8, 0.45, 0.3],
                        seed: 16,
                    },
                ),
            ),
            // On the walls.
            obj(
                "whiteboard",
                rect(
                    v(0.4, 0.15, LAB_FRONT_Z + 0.01),
                    DVec3::Z,
                    DVec3::X,
                    1.2,
                    0.6,
                ),
                grid(
                    0.1,
                    0.006,
                    [0.3, 0.4, 0.75],
                    noisy(Texture::Solid { colour: white }, 0.03, 0.8, 21),
                ),
            ),
            obj(
                "poster",
                rect(
                    v(-1.9, 0.4, LAB_FRONT_Z + 0.01),
                    DVec3::Z,
                    DVec3::X,
                    0.4,
                    0.55,
                ),
                noisy(
                    checker(0.05, [0.9, 0.75, 0.2], [0.2, 0.25, 0.6]),
                    0.2,
                    0.5,
                    22,
                ),
            ),
            obj(
                "left poster",
                rect(v(-3.09, 0.3, -1.0), DVec3::X, DVec3::NEG_Z, 0.5, 0.7),
                noisy(
                    stripes(0.04, 45.0, [0.95, 0.9, 0.85], [0.1, 0.5, 0.55]),
                    0.1,
                    0.6,
                    23,
                ),
            ),
            obj(
                "notice board",
                rect(
                    v(LAB_RIGHT_X - 0.01, 0.1, 0.6),
                    DVec3::NEG_X,
                    DVec3::Z,
                    0.9,
                    0.5,
                ),
                detailed(
                    0.12,
                    [0.7, 0.55, 0.35],
                    [0.95, 0.92, 0.8],
                    [0.6, 0.1, 0.1],
                    24,
                ),
            ),
            obj(
                "back poster",
                rect(
                    v(0.9, 0.3, LAB_BACK_Z - 0.01),
                    DVec3::NEG_Z,
                    DVec3::NEG_X,
                    0.6,
                    0.45,
                ),
                noisy(
                    checker(0.08, [0.85, 0.3, 0.3], [0.95, 0.9, 0.5]),
                    0.05,
                    0.55,
                    25,
                ),
            ),
            obj(
                "door",
                rect(
                    v(-1.7, -0.4, LAB_BACK_Z - 0.01),
                    DVec3::NEG_Z,
                    DVec3::NEG_X,
                    0.45,
                    1.0,
                ),
                noisy(
                    stripes(0.03, 90.0, [0.5, 0.32, 0.2], [0.45, 0.28, 0.17]),
                    0.25,
                    0.7,
                    26,
                ),
            ),
            obj(
                "rug",
                rect(
                    v(0.1, LAB_FLOOR_Y + 0.005, -0.9),
                    DVec3::Y,
                    DVec3::X,
                    1.3,
                    0.9,
                ),
                detailed(
                    0.15,
                    [0.7, 0.2, 0.15],
                    [0.9, 0.6, 0.2],
                    [0.15, 0.1, 0.3],
                    27,
                ),
            ),
            obj(
                "ceiling light 1",
                rect(
                    v(0.2, LAB_CEILING_Y - 0.005, -1.2),
                    DVec3::NEG_Y,
                    DVec3::X,
                    0.6,
                    0.3,
                ),
                grid(
                    0.1,
                    0.01,
                    [0.7, 0.7, 0.7],
                    Texture::Solid {
                        colour: [1.0, 1.0, 0.97],
                    },
                ),
            ),
            obj(
                "ceiling light 2",
                rect(
                    v(0.2, LAB_CEILING_Y - 0.005, 1.6),
                    DVec3::NEG_Y,
                    DVec3::X,
                    0.6,
                    0.3,
                ),
                grid(
                    0.1,
                    0.01,
                    [0.7, 0.7, 0.7],
                    Texture::Solid {
                        colour: [1.0, 1.0, 0.97],
                    },
                ),
            ),
        ];

        // The table: top, four legs, and things on it.
        let table_c = v(0.15, -0.66, -1.15);
        let table_yaw = 8.0f64;
        let rot = DQuat::from_rotation_y(table_yaw.to_radians());
        objects.push(obj(
            "table top",
            cuboid(table_c, v(0.75, 0.025, 0.45), table_yaw),
            detailed(
                0.1,
                [0.75, 0.6, 0.4],
                [0.65, 0.5, 0.32],
                [0.35, 0.25, 0.15],
                31,
            ),
        ));
        for (k, (sx, sz)) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
            .into_iter()
            .enumerate()
        {
            let local = v(sx * 0.68, 0.0, sz * 0.38);
            let c = round_mm(table_c + rot * local + v(0.0, -0.025 - 0.37, 0.0));
            objects.push(obj(
                &format!("table leg {}", k + 1),
                cuboid(c, v(0.025, 0.37, 0.025), table_yaw),
                stripes(0.02, 90.0, [0.3, 0.3, 0.32], [0.5, 0.5, 0.52]),
            ));
        }
        let top_y = table_c.y + 0.025;
        objects.extend([
            obj(
                "ball",
                ball(v(0.3, top_y + 0.145, -0.82), 0.145),
                checker(0.04, [0.95, 0.95, 0.95], [0.85, 0.1, 0.1]),
            ),
            obj(
                "mug",
                cuboid(v(-0.3, top_y + 0.06, -1.1), v(0.045, 0.06, 0.045), 30.0),
                stripes(0.015, 90.0, [0.2, 0.45, 0.85], [0.95, 0.95, 0.95]),
            ),
            obj(
                "book",
                cuboid(v(-0.05, top_y + 0.02, -1.35), v(0.15, 0.02, 0.11), 25.0),
                detailed(0.05, [0.2, 0.55, 0.3], [0.9, 0.85, 0.7], dark, 32),
            ),
            // Furniture around the room.
            obj(
                "pillar",
                cuboid(v(-1.25, 0.05, -1.5), v(0.18, 1.46, 0.18), 20.0),
                detailed(
                    0.12,
                    [0.85, 0.85, 0.82],
                    [0.7, 0.7, 0.72],
                    [0.4, 0.4, 0.45],
                    33,
                ),
            ),
            obj(
                "shelf",
                cuboid(v(2.1, -0.35, -1.6), v(0.22, 1.05, 0.6), -20.0),
                grid(
                    0.3,
                    0.03,
                    [0.3, 0.2, 0.12],
                    detailed(
                        0.06,
                        [0.8, 0.3, 0.2],
                        [0.25, 0.35, 0.7],
                        [0.9, 0.85, 0.6],
                        34,
                    ),
                ),
            ),
            obj(
                "globe",
                ball(v(2.05, 0.84, -1.55), 0.14),
                Texture::Noise {
                    scale_m: 0.03,
                    octaves: 5,
                    a: [0.1, 0.3, 0.7],
                    b: [0.3, 0.7, 0.25],
                    seed: 35,
                },
            ),
            obj(
                "big ball",
                ball(v(-1.7, -0.85, 1.7), 0.55),
                detailed(0.08, [0.95, 0.8, 0.2], [0.3, 0.2, 0.6], [0.1, 0.1, 0.1], 36),
            ),
            obj(
                "cabinet",
                cuboid(v(1.6, -0.6, 2.9), v(0.6, 0.8, 0.35), 0.0),
                grid(
                    0.2,
                    0.01,
                    [0.25, 0.25, 0.25],
                    noisy(
                        Texture::Solid {
                            colour: [0.6, 0.62, 0.66],
                        },
                        0.04,
                        0.7,
                        37,
                    ),
                ),
            ),
            obj(
                "globe on cabinet",
                ball(v(1.5, 0.5, 2.85), 0.3),
                checker(0.06, [0.2, 0.6, 0.8], [0.9, 0.9, 0.85]),
            ),
            obj(
                "printer",
                cuboid(v(-0.9, -0.9, -3.3), v(0.35, 0.5, 0.35), -10.0),
                detailed(0.07, [0.8, 0.8, 0.8], [0.55, 0.55, 0.58], dark, 38),
            ),
            obj(
                "crate",
                cuboid(v(-2.0, -1.1, -0.5), v(0.3, 0.3, 0.3), 25.0),
                grid(
                    0.1,
                    0.012,
                    [0.35, 0.22, 0.1],
                    noisy(
                        stripes(0.05, 0.0, [0.75, 0.6, 0.35], [0.7, 0.52, 0.3]),
                        0.1,
                        0.7,
                        39,
                    ),
                ),
            ),
            obj(
                "chair seat",
                cuboid(v(0.9, -0.95, 1.1), v(0.25, 0.04, 0.25), 15.0),
                detailed(
                    0.05,
                    [0.2, 0.2, 0.25],
                    [0.35, 0.35, 0.4],
                    [0.6, 0.6, 0.65],
                    40,
                ),
            ),
            obj(
                "chair back",
                cuboid(v(0.96, -0.55, 1.33), v(0.25, 0.36, 0.03), 15.0),
                detailed(
                    0.05,
                    [0.2, 0.2, 0.25],
                    [0.35, 0.35, 0.4],
                    [0.6, 0.6, 0.65],
                    41,
                ),
            ),
            obj(
                "lamp",
                ball(v(-0.6, 0.9, -0.7), 0.15),
                stripes(0.02, 0.0, [1.0, 0.95, 0.7], [0.9, 0.7, 0.3]),
            ),
            obj(
                "lamp cord",
                cuboid(v(-0.6, 1.275, -0.7), v(0.006, 0.225, 0.006), 0.0),
                Texture::Solid { colour: dark },
            ),
            obj(
                "plant pot",
                cuboid(v(1.3, -1.1, 0.0), v(0.2, 0.3, 0.2), 10.0),
                noisy(
                    stripes(0.03, 90.0, [0.7, 0.35, 0.2], [0.6, 0.3, 0.17]),
                    0.06,
                    0.7,
                    42,
                ),
            ),
            obj(
                "plant",
                ball(v(1.3, -0.55, 0.0), 0.28),
                Texture::Noise {
                    scale_m: 0.02,
                    octaves: 5,
                    a: [0.05, 0.3, 0.05],
                    b: [0.4, 0.8, 0.3],
                    seed: 43,
                },
            ),
        ]);
        Scene {
            objects,
            background: [1.0, 0.0, 1.0],
        }
    }

    /// A perspective test scene: three fronto-parallel detailed rectangles at forward depths
    /// 1 m (left), 2 m (centre) and 3.5 m (right) in front of a wall 6 m ahead, inside a closed
    /// box room (floor 1.5 m below, ceiling 2 m above, side walls at 4 m, back wall 4 m behind).
    pub fn planes() -> Scene {
        let room = |name: &str, point: DVec3, normal: DVec3, u: DVec3, seed: u32| {
            obj(
                name,
                wall(point, normal, u),
                detailed(
                    0.5,
                    [0.6, 0.6, 0.65],
                    [0.45, 0.45, 0.5],
                    [0.25, 0.25, 0.3],
                    seed,
                ),
            )
        };
        Scene {
            objects: vec![
                room("floor", v(0.0, -1.5, 0.0), DVec3::Y, DVec3::X, 1),
                room("ceiling", v(0.0, 2.0, 0.0), DVec3::NEG_Y, DVec3::X, 2),
                room("left wall", v(-4.0, 0.0, 0.0), DVec3::X, DVec3::NEG_Z, 3),
                room("right wall", v(4.0, 0.0, 0.0), DVec3::NEG_X, DVec3::Z, 4),
                room("back wall", v(0.0, 0.0, 4.0), DVec3::NEG_Z, DVec3::NEG_X, 5),
                obj(
                    "far wall",
                    wall(v(0.0, 0.0, -6.0), DVec3::Z, DVec3::X),
                    detailed(
                        0.4,
                        [0.55, 0.65, 0.8],
                        [0.42, 0.5, 0.68],
                        [0.2, 0.25, 0.4],
                        6,
                    ),
                ),
                obj(
                    "near plane",
                    rect(v(-0.45, -0.1, -1.0), DVec3::Z, DVec3::X, 0.25, 0.35),
                    detailed(0.05, [0.9, 0.3, 0.2], [0.95, 0.85, 0.4], [0.1, 0.1, 0.1], 7),
                ),
                obj(
                    "middle plane",
                    rect(v(0.0, 0.1, -2.0), DVec3::Z, DVec3::X, 0.45, 0.6),
                    detailed(0.1, [0.2, 0.7, 0.3], [0.9, 0.9, 0.8], [0.1, 0.1, 0.1], 8),
                ),
                obj(
                    "far plane",
                    rect(v(1.3, 0.0, -3.5), DVec3::Z, DVec3::X, 0.7, 0.9),
                    detailed(0.17, [0.3, 0.3, 0.85], [0.9, 0.8, 0.6], [0.1, 0.1, 0.1], 9),
                ),
            ],
            background: [1.0, 0.0, 1.0],
        }
    }

    /// A museum hall for the 3DoF+ rigs (after the Technicolor Museum sequence): the viewer (the
    /// rig centre) stands at the origin, eye height 1.6 m, in a 10 x 4 m hall that extends 7 m
    /// ahead (`-z`) and 3 m behind. Occluders and exhibits at many depths in front: a bench
    /// (~1.0 m), two sculptures on pedestals (a sphere ~1.6 m, a box figure ~2.3 m), two square
    /// pillars (~2.3 m and ~3.0 m) that hide parts of the hall from some cameras, a large
    /// sphere on a plinth (~4.5 m) and a tall display case (~5.0 m); paintings on the back and
    /// side walls, a patterned floor. Every ray from near the origin hits something.
    pub fn museum() -> Scene {
        let floor_y = -1.6;
        let ceiling_y = 2.4;
        let wall_tex = |a: Rgb, b: Rgb, seed: u32| detailed(0.5, a, b, [0.3, 0.28, 0.25], seed);
        let painting =
            |name: &str, at: DVec3, normal: DVec3, u: DVec3, w: f64, h: f64, seed: u32| {
                obj(
                    name,
                    rect(at, normal, u, w, h),
                    noisy(
                        detailed(
                            0.06,
                            [0.8, 0.35, 0.2],
                            [0.2, 0.4, 0.75],
                            [0.05, 0.05, 0.05],
                            seed,
                        ),
                        0.04,
                        0.6,
                        seed + 1,
                    ),
                )
            };
        let stone = |seed: u32| {
            noisy(
                detailed(
                    0.08,
                    [0.82, 0.8, 0.76],
                    [0.7, 0.68, 0.64],
                    [0.45, 0.43, 0.4],
                    seed,
                ),
                0.03,
                0.75,
                seed + 1,
            )
        };
        let pedestal = |name: &str, x: f64, z: f64, h: f64| {
            obj(
                name,
                cuboid(v(x, floor_y + h / 2.0, z), v(0.25, h / 2.0, 0.25), 0.0),
                stone(70 + (x * 10.0).abs() as u32),
            )
        };
        Scene {
            objects: vec![
                obj(
                    "floor",
                    wall(v(0.0, floor_y, 0.0), DVec3::Y, DVec3::X),
                    checker(0.6, [0.75, 0.72, 0.66], [0.3, 0.28, 0.26]),
                ),
                obj(
                    "ceiling",
                    wall(v(0.0, ceiling_y, 0.0), DVec3::NEG_Y, DVec3::X),
                    grid(
                        1.0,
                        0.03,
                        [0.5, 0.5, 0.5],
                        checker(0.25, [0.9, 0.9, 0.88], [0.82, 0.82, 0.8]),
                    ),
                ),
                obj(
                    "back wall",
                    wall(v(0.0, 0.0, -7.0), DVec3::Z, DVec3::X),
                    wall_tex([0.75, 0.62, 0.5], [0.68, 0.55, 0.44], 61),
                ),
                obj(
                    "wall behind",
                    wall(v(0.0, 0.0, 3.0), DVec3::NEG_Z, DVec3::NEG_X),
                    wall_tex([0.6, 0.62, 0.7], [0.52, 0.55, 0.62], 62),
                ),
                obj(
                    "left wall",
                    wall(v(-5.0, 0.0, 0.0), DVec3::X, DVec3::NEG_Z),
                    wall_tex([0.62, 0.7, 0.6], [0.55, 0.62, 0.52], 63),
                ),
                obj(
                    "right wall",
                    wall(v(5.0, 0.0, 0.0), DVec3::NEG_X, DVec3::Z),
                    wall_tex([0.72, 0.66, 0.58], [0.64, 0.58, 0.5], 64),
                ),
                painting(
                    "painting ahead",
                    v(-1.2, 0.2, -6.99),
                    DVec3::Z,
                    DVec3::X,
                    1.2,
                    0.8,
                    65,
                ),
                painting(
                    "painting ahead right",
                    v(2.4, 0.0, -6.99),
                    DVec3::Z,
                    DVec3::X,
                    0.7,
                    0.9,
                    67,
                ),
                painting(
                    "painting left",
                    v(-4.99, 0.1, -3.0),
                    DVec3::X,
                    DVec3::NEG_Z,
                    1.0,
                    0.7,
                    69,
                ),
                painting(
                    "painting right",
                    v(4.99, 0.3, -2.0),
                    DVec3::NEG_X,
                    DVec3::Z,
                    0.9,
                    0.6,
                    71,
                ),
                obj(
                    "bench",
                    cuboid(v(0.5, floor_y + 0.22, -1.1), v(0.7, 0.22, 0.2), 10.0),
                    noisy(
                        stripes(0.04, 0.0, [0.45, 0.28, 0.15], [0.35, 0.2, 0.1]),
                        0.05,
                        0.7,
                        73,
                    ),
                ),
                pedestal("pedestal left", -0.7, -1.7, 1.1),
                obj(
                    "sculpture sphere",
                    ball(v(-0.7, floor_y + 1.1 + 0.28, -1.7), 0.28),
                    checker(0.07, [0.9, 0.85, 0.75], [0.55, 0.35, 0.25]),
                ),
                pedestal("pedestal right", 1.3, -2.5, 0.9),
                obj(
                    "sculpture figure",
                    cuboid(
                        v(1.3, floor_y + 0.9 + 0.45, -2.5),
                        v(0.15, 0.45, 0.12),
                        30.0,
                    ),
                    noisy(
                        checker(0.05, [0.35, 0.45, 0.6], [0.75, 0.8, 0.85]),
                        0.02,
                        0.7,
                        75,
                    ),
                ),
                obj(
                    "pillar left",
                    cuboid(v(-1.9, 0.4, -2.8), v(0.25, 2.0, 0.25), 0.0),
                    stone(77),
                ),
                obj(
                    "pillar right",
                    cuboid(v(2.3, 0.4, -3.6), v(0.25, 2.0, 0.25), 0.0),
                    stone(79),
                ),
                obj(
                    "plinth",
                    cuboid(v(-0.4, floor_y + 0.3, -5.2), v(0.6, 0.3, 0.6), 15.0),
                    stone(81),
                ),
                obj(
                    "globe",
                    ball(v(-0.4, floor_y + 0.6 + 0.55, -5.2), 0.55),
                    noisy(
                        stripes(0.08, 30.0, [0.2, 0.5, 0.7], [0.85, 0.8, 0.55]),
                        0.05,
                        0.7,
                        83,
                    ),
                ),
                obj(
                    "display case",
                    cuboid(v(3.2, 0.0, -5.6), v(0.5, 1.6, 0.35), -20.0),
                    grid(
                        0.3,
                        0.02,
                        [0.1, 0.1, 0.1],
                        checker(0.1, [0.6, 0.75, 0.8], [0.45, 0.6, 0.65]),
                    ),
                ),
            ],
            background: [1.0, 0.0, 1.0],
        }
    }
}
