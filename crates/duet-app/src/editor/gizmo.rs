//! The viewport gizmo of the selected keypose: a disc on the ground at the character's root to
//! drag it across the floor, a ring about the vertical axis to turn it, and, when a joint is
//! selected, three rings about that joint's local axes to turn the joint. The maths (rays,
//! plane hits, ring angles, hover tests) are pure functions; [`Drag`] keeps the drag.

use duet_render::OrbitCamera;
use glam::{Vec2, Vec3};

/// Radius of the rotation ring on the ground, in metres.
pub const RING_RADIUS_M: f32 = 0.75;
/// Radius of a selected joint's rotation rings, in metres.
pub const JOINT_RING_RADIUS_M: f32 = 0.2;
/// How close (in points) the mouse must come to a handle to grab it.
pub const GRAB_POINTS: f32 = 9.0;
/// Radius of the translate disc, in points on screen.
pub const DISC_POINTS: f32 = 12.0;
const RING_SEGMENTS: usize = 64;

/// A ray from the camera through a pixel of a viewport of `size` (any unit, e.g. points).
pub fn screen_ray(camera: &OrbitCamera, pixel: Vec2, size: Vec2) -> (Vec3, Vec3) {
    camera.ray(pixel, size)
}

/// Where a ray meets the horizontal plane `y = height`, if it does in front of its origin.
pub fn plane_hit(origin: Vec3, dir: Vec3, height: f32) -> Option<Vec3> {
    if dir.y.abs() < 1e-6 {
        return None;
    }
    let t = (height - origin.y) / dir.y;
    (t > 0.0 && t.is_finite()).then(|| origin + dir * t)
}

/// The angle of `point` about the vertical axis through `centre`, in radians, measured like a
/// yaw: 0 along +Z, positive towards +X (a rotation about +Y takes +Z to (sin a, 0, cos a)).
pub fn ring_angle(centre: Vec3, point: Vec3) -> Option<f32> {
    let d = point - centre;
    (d.x * d.x + d.z * d.z > 1e-10).then(|| d.x.atan2(d.z))
}

/// The signed change from angle `from` to angle `to`, wrapped into (-pi, pi], so that a drag
/// across the +-pi seam turns a little, not a full turn back.
pub fn angle_delta(from: f32, to: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    let d = (to - from).rem_euclid(TAU);
    if d > PI { d - TAU } else { d }
}

/// The distance from `p` to the nearest segment of a polyline.
pub fn distance_to_polyline(p: Vec2, points: &[Vec2]) -> f32 {
    points
        .windows(2)
        .map(|w| distance_to_segment(p, w[0], w[1]))
        .fold(f32::INFINITY, f32::min)
}

fn distance_to_segment(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let t = if ab.length_squared() > 1e-12 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t).distance(p)
}

/// The ring's points on the ground around `centre`, closed.
pub fn ring_points(centre: Vec3) -> Vec<Vec3> {
    (0..=RING_SEGMENTS)
        .map(|i| {
            let a = i as f32 / RING_SEGMENTS as f32 * std::f32::consts::TAU;
            Vec3::new(
                centre.x + RING_RADIUS_M * a.sin(),
                0.0,
                centre.z + RING_RADIUS_M * a.cos(),
            )
        })
        .collect()
}

/// A gizmo part the mouse can hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Handle {
    Translate,
    Rotate,
    /// The selected joint's ring about its local axis 0 (X), 1 (Y) or 2 (Z).
    JointRing(usize),
    /// An inverse-kinematics handle on this joint (a hand, an ankle, the head, the hips).
    Effector(usize),
    /// The free-rotation ball inside the selected joint's rings.
    JointBall,
}

/// How close (in points) the mouse must come to an IK handle.
pub const EFFECTOR_POINTS: f32 = 7.0;

/// The IK handle under `mouse`: the nearest of `effectors` (joint, world position) within reach.
pub fn hover_effector(
    camera: &OrbitCamera,
    size: Vec2,
    effectors: &[(usize, Vec3)],
    mouse: Vec2,
) -> Option<usize> {
    effectors
        .iter()
        .filter_map(|&(j, p)| {
            let d = camera.project(p, size)?.distance(mouse);
            (d <= EFFECTOR_POINTS).then_some((j, d))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(j, _)| j)
}

/// Draws the IK handles as small squares.
pub fn paint_effectors(
    painter: &egui::Painter,
    rect: egui::Rect,
    camera: &OrbitCamera,
    effectors: &[(usize, Vec3)],
    active: Option<Handle>,
) {
    let to_screen = screen_mapper(camera, rect);
    for &(j, p) in effectors {
        if let Some(c) = to_screen(p) {
            let fill = if active == Some(Handle::Effector(j)) {
                egui::Color32::from_rgb(255, 200, 40)
            } else {
                egui::Color32::from_rgb(240, 240, 240)
            };
            painter.rect_filled(
                egui::Rect::from_center_size(c, egui::vec2(8.0, 8.0)),
                1.0,
                fill,
            );
        }
    }
}

/// A selected joint's rings: its world position and its local axes (unit, world space).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointRings {
    pub centre: Vec3,
    pub axes: [Vec3; 3],
}

impl JointRings {
    /// Two unit vectors spanning the plane of the ring about `axis`.
    fn plane(&self, axis: usize) -> (Vec3, Vec3) {
        let n = self.axes[axis];
        let u = self.axes[(axis + 1) % 3];
        (u, n.cross(u))
    }

    /// The closed ring about local axis `axis`.
    pub fn ring(&self, axis: usize) -> Vec<Vec3> {
        let (u, v) = self.plane(axis);
        (0..=RING_SEGMENTS)
            .map(|i| {
                let a = i as f32 / RING_SEGMENTS as f32 * std::f32::consts::TAU;
                self.centre + JOINT_RING_RADIUS_M * (u * a.cos() + v * a.sin())
            })
            .collect()
    }

    /// The angle (radians, right-handed about the axis) of a point in the ring's plane.
    pub fn angle(&self, axis: usize, point: Vec3) -> Option<f32> {
        let (u, v) = self.plane(axis);
        let d = point - self.centre;
        let (x, y) = (d.dot(u), d.dot(v));
        (x * x + y * y > 1e-12).then(|| y.atan2(x))
    }

    /// Whether `mouse` is on the ball: the middle half of the rings' radius on screen (rings
    /// seen edge-on cross there, so the ball wins over them).
    pub fn on_ball(&self, camera: &OrbitCamera, size: Vec2, mouse: Vec2) -> bool {
        let (Some(c), Some(edge)) = (
            camera.project(self.centre, size),
            camera.project(self.centre + self.axes[1] * JOINT_RING_RADIUS_M, size),
        ) else {
            return false;
        };
        let radius = c.distance(edge).max(8.0);
        c.distance(mouse) < 0.5 * radius
    }

    /// The ring under `mouse` (viewport points), the nearest within grabbing distance.
    pub fn hover(&self, camera: &OrbitCamera, size: Vec2, mouse: Vec2) -> Option<usize> {
        (0..3)
            .filter_map(|axis| {
                let ring: Option<Vec<Vec2>> = self
                    .ring(axis)
                    .into_iter()
                    .map(|p| camera.project(p, size))
                    .collect();
                let d = distance_to_polyline(mouse, &ring?);
                (d <= GRAB_POINTS).then_some((axis, d))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(axis, _)| axis)
    }
}

/// Where a ray meets the plane through `point` with normal `normal`, in front of its origin.
pub fn ray_plane(origin: Vec3, dir: Vec3, point: Vec3, normal: Vec3) -> Option<Vec3> {
    let denom = dir.dot(normal);
    if denom.abs() < 1e-6 {
        return None;
    }
    let t = (point - origin).dot(normal) / denom;
    (t > 0.0 && t.is_finite()).then(|| origin + dir * t)
}

/// Which handle is under `mouse` (viewport points): the disc wins over the ring.
pub fn hover(camera: &OrbitCamera, size: Vec2, centre: Vec3, mouse: Vec2) -> Option<Handle> {
    let ground = Vec3::new(centre.x, 0.0, centre.z);
    if let Some(c) = camera.project(ground, size)
        && c.distance(mouse) <= DISC_POINTS
    {
        return Some(Handle::Translate);
    }
    let ring: Option<Vec<Vec2>> = ring_points(ground)
        .into_iter()
        .map(|p| camera.project(p, size))
        .collect();
    match ring {
        Some(ring) if distance_to_polyline(mouse, &ring) <= GRAB_POINTS => Some(Handle::Rotate),
        _ => None,
    }
}

/// A drag in progress: the handle and where the mouse met the ground (or the ring angle) at the
/// last frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drag {
    Translate {
        last: Vec3,
    },
    Rotate {
        centre: Vec3,
        last: f32,
    },
    JointRing {
        rings: JointRings,
        axis: usize,
        last: f32,
    },
    /// An IK handle dragged in the plane through it that faces the camera.
    Effector {
        joint: usize,
        point: Vec3,
        normal: Vec3,
    },
    /// The ball: the mouse's point on the plane through the joint facing the camera, as the
    /// last step left it.
    Ball {
        centre: Vec3,
        normal: Vec3,
        last: Vec3,
    },
}

/// The change a drag step asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    /// Metres on the ground (x, z).
    Translate([f32; 2]),
    Degrees(f32),
    /// Degrees about the selected joint's local axis.
    JointDegrees(usize, f32),
    /// Where an IK handle's joint is to go (world).
    Effector(usize, Vec3),
    /// A free turn of the selected joint (world rotation).
    Ball(glam::Quat),
}

impl Drag {
    /// Starts a drag on `handle` with the mouse ray; `None` when the ray misses the ground.
    pub fn start(handle: Handle, centre: Vec3, origin: Vec3, dir: Vec3) -> Option<Self> {
        if let Handle::JointRing(_) | Handle::Effector(_) | Handle::JointBall = handle {
            return None;
        }
        let hit = plane_hit(origin, dir, 0.0)?;
        match handle {
            Handle::Translate => Some(Self::Translate { last: hit }),
            Handle::Rotate => {
                let centre = Vec3::new(centre.x, 0.0, centre.z);
                ring_angle(centre, hit).map(|last| Self::Rotate { centre, last })
            }
            Handle::JointRing(_) | Handle::Effector(_) | Handle::JointBall => None,
        }
    }

    /// Starts turning a joint with the ball, the mouse ray meeting the plane through the joint
    /// that faces the camera.
    pub fn start_ball(centre: Vec3, camera: &OrbitCamera, origin: Vec3, dir: Vec3) -> Option<Self> {
        let normal = (camera.eye() - camera.target).normalize_or_zero();
        let last = ray_plane(origin, dir, centre, normal)?;
        Some(Self::Ball {
            centre,
            normal,
            last,
        })
    }

    /// Starts dragging the IK handle on `joint` at `point`, in the plane facing the camera.
    pub fn start_effector(joint: usize, point: Vec3, camera: &OrbitCamera) -> Self {
        let normal = (camera.eye() - camera.target).normalize_or_zero();
        Self::Effector {
            joint,
            point,
            normal,
        }
    }

    /// Starts a drag on a joint's ring about `axis`; `None` when the ray misses its plane.
    pub fn start_ring(rings: JointRings, axis: usize, origin: Vec3, dir: Vec3) -> Option<Self> {
        let hit = ray_plane(origin, dir, rings.centre, rings.axes[axis])?;
        rings
            .angle(axis, hit)
            .map(|last| Self::JointRing { rings, axis, last })
    }

    /// Moves the drag to a new mouse ray and returns the change since the last step.
    pub fn update(&mut self, origin: Vec3, dir: Vec3) -> Option<Step> {
        // The ring turns with the joint: angles are measured in the plane the drag began in.
        if let Self::Effector {
            joint,
            point,
            normal,
        } = self
        {
            let hit = ray_plane(origin, dir, *point, *normal)?;
            return Some(Step::Effector(*joint, hit));
        }
        if let Self::Ball {
            centre,
            normal,
            last,
        } = self
        {
            // Rolling the ball: the point under the mouse moves across the plane, the joint
            // turns about the axis in the plane perpendicular to that motion, a radian per ring
            // radius dragged.
            let hit = ray_plane(origin, dir, *centre, *normal)?;
            let moved = hit - *last;
            *last = hit;
            let axis = normal.cross(moved).try_normalize()?;
            let angle = moved.length() / JOINT_RING_RADIUS_M;
            return Some(Step::Ball(glam::Quat::from_axis_angle(axis, angle)));
        }
        if let Self::JointRing { rings, axis, last } = self {
            let hit = ray_plane(origin, dir, rings.centre, rings.axes[*axis])?;
            let a = rings.angle(*axis, hit)?;
            let d = angle_delta(*last, a);
            *last = a;
            return Some(Step::JointDegrees(*axis, d.to_degrees()));
        }
        let hit = plane_hit(origin, dir, 0.0)?;
        match self {
            Self::Translate { last } => {
                let d = hit - *last;
                *last = hit;
                Some(Step::Translate([d.x, d.z]))
            }
            Self::Rotate { centre, last } => {
                let a = ring_angle(*centre, hit)?;
                let d = angle_delta(*last, a);
                *last = a;
                Some(Step::Degrees(d.to_degrees()))
            }
            Self::JointRing { .. } | Self::Effector { .. } | Self::Ball { .. } => None,
        }
    }

    pub fn handle(&self) -> Handle {
        match self {
            Self::Translate { .. } => Handle::Translate,
            Self::Rotate { .. } => Handle::Rotate,
            Self::JointRing { axis, .. } => Handle::JointRing(*axis),
            Self::Effector { joint, .. } => Handle::Effector(*joint),
            Self::Ball { .. } => Handle::JointBall,
        }
    }
}

/// Where a world point shows in the viewport `rect` (screen points), through the camera.
pub(crate) fn screen_mapper(
    camera: &OrbitCamera,
    rect: egui::Rect,
) -> impl Fn(Vec3) -> Option<egui::Pos2> + '_ {
    let size = Vec2::new(rect.width(), rect.height());
    move |p| {
        camera
            .project(p, size)
            .map(|q| egui::pos2(rect.min.x + q.x, rect.min.y + q.y))
    }
}

/// Draws the gizmo over the viewport with egui's painter.
pub fn paint(
    painter: &egui::Painter,
    rect: egui::Rect,
    camera: &OrbitCamera,
    centre: Vec3,
    color: egui::Color32,
    active: Option<Handle>,
) {
    let to_screen = screen_mapper(camera, rect);
    let ground = Vec3::new(centre.x, 0.0, centre.z);
    let highlight = egui::Color32::from_rgb(255, 200, 40);
    let ring: Option<Vec<egui::Pos2>> = ring_points(ground).into_iter().map(&to_screen).collect();
    if let Some(ring) = ring {
        let (width, c) = if active == Some(Handle::Rotate) {
            (4.0, highlight)
        } else {
            (2.5, color)
        };
        painter.add(egui::Shape::line(ring, egui::Stroke::new(width, c)));
    }
    if let Some(c) = to_screen(ground) {
        let fill = if active == Some(Handle::Translate) {
            highlight
        } else {
            color
        };
        painter.circle(
            c,
            DISC_POINTS * 0.7,
            fill,
            egui::Stroke::new(2.0, egui::Color32::WHITE),
        );
    }
}

/// The colours of the joint rings about X, Y and Z.
pub const AXIS_COLOURS: [egui::Color32; 3] = [
    egui::Color32::from_rgb(220, 60, 60),
    egui::Color32::from_rgb(60, 180, 60),
    egui::Color32::from_rgb(60, 110, 230),
];

/// Draws a selected joint's rings and a dot on the joint.
pub fn paint_joint_rings(
    painter: &egui::Painter,
    rect: egui::Rect,
    camera: &OrbitCamera,
    rings: &JointRings,
    active: Option<Handle>,
) {
    let to_screen = screen_mapper(camera, rect);
    for axis in 0..3 {
        let points: Option<Vec<egui::Pos2>> =
            rings.ring(axis).into_iter().map(&to_screen).collect();
        if let Some(points) = points {
            let width = if active == Some(Handle::JointRing(axis)) {
                4.0
            } else {
                2.0
            };
            painter.add(egui::Shape::line(
                points,
                egui::Stroke::new(width, AXIS_COLOURS[axis]),
            ));
        }
    }
    if let Some(c) = to_screen(rings.centre) {
        painter.circle(
            c,
            4.0,
            egui::Color32::from_rgb(255, 200, 40),
            egui::Stroke::new(1.0, egui::Color32::BLACK),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> OrbitCamera {
        OrbitCamera {
            yaw: 0.4,
            pitch: 0.5,
            ..Default::default()
        }
    }

    #[test]
    fn a_ray_through_the_projection_of_a_ground_point_hits_that_point() {
        let size = Vec2::new(800.0, 450.0);
        let p = Vec3::new(0.7, 0.0, -0.3);
        let pixel = camera().project(p, size).unwrap();
        let (o, d) = screen_ray(&camera(), pixel, size);
        let hit = plane_hit(o, d, 0.0).unwrap();
        assert!(hit.distance(p) < 1e-3, "{hit} vs {p}");
    }

    #[test]
    fn rays_parallel_to_or_away_from_the_plane_miss_it() {
        assert_eq!(plane_hit(Vec3::Y, Vec3::X, 0.0), None);
        assert_eq!(plane_hit(Vec3::Y, Vec3::Y, 0.0), None);
        assert_eq!(
            plane_hit(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.0, -1.0, 0.0), 0.5),
            Some(Vec3::new(1.0, 0.5, 3.0))
        );
    }

    #[test]
    fn ring_angles_follow_the_yaw_convention_and_wrap() {
        let c = Vec3::new(1.0, 0.0, 1.0);
        assert!(ring_angle(c, c + Vec3::Z).unwrap().abs() < 1e-6);
        let quarter = ring_angle(c, c + Vec3::X).unwrap();
        assert!((quarter - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        // A rotation about +Y by the ring angle takes +Z to the point's direction.
        let a = ring_angle(c, c + Vec3::new(0.3, 0.0, -0.8)).unwrap();
        let turned = glam::Quat::from_rotation_y(a) * Vec3::Z;
        assert!(
            turned
                .normalize_or_zero()
                .abs_diff_eq(Vec3::new(0.3, 0.0, -0.8).normalize_or_zero(), 1e-5)
        );
        assert_eq!(ring_angle(c, c + Vec3::Y), None);
        assert!((angle_delta(3.1, -3.1) - (std::f32::consts::TAU - 6.2)).abs() < 1e-5);
        assert!((angle_delta(-3.1, 3.1) + (std::f32::consts::TAU - 6.2)).abs() < 1e-5);
        assert!((angle_delta(0.2, 0.5) - 0.3).abs() < 1e-6);
    }

    #[test]
    fn dragging_the_disc_moves_by_the_ground_distance_under_the_mouse() {
        let cam = camera();
        let size = Vec2::new(800.0, 450.0);
        let centre = Vec3::new(0.2, 0.9, 0.1);
        let from = cam.project(Vec3::new(0.2, 0.0, 0.1), size).unwrap();
        assert_eq!(hover(&cam, size, centre, from), Some(Handle::Translate));
        let (o, d) = screen_ray(&cam, from, size);
        let mut drag = Drag::start(Handle::Translate, centre, o, d).unwrap();
        let to = cam.project(Vec3::new(0.7, 0.0, -0.4), size).unwrap();
        let (o, d) = screen_ray(&cam, to, size);
        let Some(Step::Translate([dx, dz])) = drag.update(o, d) else {
            panic!("a translate drag steps by a translation");
        };
        assert!(
            (dx - 0.5).abs() < 1e-3 && (dz + 0.5).abs() < 1e-3,
            "{dx} {dz}"
        );
    }

    #[test]
    fn dragging_the_ring_a_quarter_turn_rotates_ninety_degrees() {
        let cam = OrbitCamera {
            pitch: 1.2,
            ..Default::default()
        };
        let size = Vec2::new(600.0, 600.0);
        let centre = Vec3::ZERO;
        let start = cam
            .project(Vec3::new(0.0, 0.0, RING_RADIUS_M), size)
            .unwrap();
        assert_eq!(hover(&cam, size, centre, start), Some(Handle::Rotate));
        let (o, d) = screen_ray(&cam, start, size);
        let mut drag = Drag::start(Handle::Rotate, centre, o, d).unwrap();
        let mut total = 0.0;
        for k in 1..=9 {
            let a = k as f32 * 10f32.to_radians();
            let p = Vec3::new(a.sin(), 0.0, a.cos()) * RING_RADIUS_M;
            let (o, d) = screen_ray(&cam, cam.project(p, size).unwrap(), size);
            if let Some(Step::Degrees(deg)) = drag.update(o, d) {
                total += deg;
            }
        }
        assert!((total - 90.0).abs() < 0.5, "{total}");
        // Far from both handles nothing is hovered.
        assert_eq!(hover(&cam, size, centre, Vec2::new(5.0, 5.0)), None);
    }

    #[test]
    fn polyline_distance_measures_to_the_nearest_segment() {
        let line = [Vec2::ZERO, Vec2::new(10.0, 0.0), Vec2::new(10.0, 10.0)];
        assert!((distance_to_polyline(Vec2::new(5.0, 3.0), &line) - 3.0).abs() < 1e-6);
        assert!((distance_to_polyline(Vec2::new(12.0, 5.0), &line) - 2.0).abs() < 1e-6);
        assert!((distance_to_polyline(Vec2::new(-3.0, -4.0), &line) - 5.0).abs() < 1e-6);
        assert!(distance_to_polyline(Vec2::ZERO, &[]).is_infinite());
    }
}
