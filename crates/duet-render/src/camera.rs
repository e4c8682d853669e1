//! An orbit camera: it circles a target point (orbit), slides it in the view plane (pan) and moves
//! towards it (zoom); it also turns screen points into rays and world points into pixels.

use glam::{Mat4, Vec2, Vec3};

/// Steepest view from above or below, short of the poles where "up" degenerates.
const MAX_PITCH: f32 = 1.5;

/// Camera looking at `target` from `distance`, turned `yaw` about +Y (0 looks along -Z, i.e. from
/// the front of a character facing +Z) and raised `pitch` above the horizon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    pub target: Vec3,
    pub yaw: f32,
    pub pitch: f32,
    pub distance: f32,
    /// Vertical field of view in radians.
    pub fov_y: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: Vec3::new(0.0, 0.9, 0.0),
            yaw: 0.0,
            pitch: 0.25,
            distance: 5.0,
            fov_y: 40f32.to_radians(),
        }
    }
}

impl OrbitCamera {
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * sy, sp, cp * cy)
    }

    pub fn view(&self) -> Mat4 {
        glam::camera::rh::view::look_at_mat4(self.eye(), self.target, Vec3::Y)
    }

    /// Projection to wgpu's clip space (depth 0..1).
    pub fn projection(&self, aspect: f32) -> Mat4 {
        let near = (self.distance * 0.02).max(1e-3);
        let far = self.distance * 50.0 + 10.0;
        glam::camera::rh::proj::directx::perspective(self.fov_y, aspect.max(1e-3), near, far)
    }

    pub fn view_projection(&self, aspect: f32) -> Mat4 {
        self.projection(aspect) * self.view()
    }

    /// Turns the camera about its target (radians).
    pub fn orbit(&mut self, d_yaw: f32, d_pitch: f32) {
        if d_yaw.is_finite() && d_pitch.is_finite() {
            self.yaw = (self.yaw + d_yaw).rem_euclid(std::f32::consts::TAU);
            self.pitch = (self.pitch + d_pitch).clamp(-MAX_PITCH, MAX_PITCH);
        }
    }

    /// Slides the target in the view plane by a drag of `pixels` in a viewport `height` pixels
    /// tall, so that the point under the cursor stays under it at the target's depth.
    pub fn pan(&mut self, pixels: Vec2, height: f32) {
        if !pixels.is_finite() || height <= 0.0 {
            return;
        }
        let world_per_pixel = 2.0 * self.distance * (self.fov_y * 0.5).tan() / height;
        let forward = (self.target - self.eye()).normalize_or_zero();
        let right = forward.cross(Vec3::Y).normalize_or_zero();
        let up = right.cross(forward);
        self.target += (-pixels.x * right + pixels.y * up) * world_per_pixel;
    }

    /// Moves towards (factor < 1) or away from (factor > 1) the target.
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance * factor).clamp(0.05, 1.0e4);
        }
    }

    /// Aims at the centre of a box and backs off until it fits the vertical field of view.
    pub fn fit(&mut self, lo: Vec3, hi: Vec3, aspect: f32) {
        if !(lo.is_finite() && hi.is_finite()) {
            return;
        }
        self.target = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(0.1);
        let half =
            (self.fov_y * 0.5).min((self.fov_y * 0.5).tan().atan2(1.0 / aspect.clamp(0.2, 5.0)));
        self.distance = radius / half.sin().max(1e-3) * 1.05;
    }

    /// Pixel coordinates (origin top left) of a world point, or `None` behind the camera.
    pub fn project(&self, p: Vec3, size: Vec2) -> Option<Vec2> {
        let clip = self.view_projection(size.x / size.y) * p.extend(1.0);
        if clip.w <= 1e-6 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        Some(Vec2::new(
            (ndc.x + 1.0) * 0.5 * size.x,
            (1.0 - ndc.y) * 0.5 * size.y,
        ))
    }

    /// The ray (origin, unit direction) through a pixel.
    pub fn ray(&self, pixel: Vec2, size: Vec2) -> (Vec3, Vec3) {
        let inverse = self.view_projection(size.x / size.y).inverse();
        let ndc = Vec2::new(pixel.x / size.x * 2.0 - 1.0, 1.0 - pixel.y / size.y * 2.0);
        let near = inverse.project_point3(ndc.extend(0.0));
        let far = inverse.project_point3(ndc.extend(1.0));
        let eye = self.eye();
        let dir = (far - near)
            .try_normalize()
            .unwrap_or((self.target - eye).normalize_or_zero());
        (eye, dir)
    }
}

/// A named or numeric view for the command line: `front`, `side`, `top`, `three-quarter`, or
/// `YAW,PITCH` in degrees (distance and target come from fitting the motion).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraAngles {
    pub yaw_deg: f32,
    pub pitch_deg: f32,
}

impl std::str::FromStr for CameraAngles {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let named = |yaw_deg, pitch_deg| Ok(Self { yaw_deg, pitch_deg });
        match s.to_ascii_lowercase().as_str() {
            "front" => named(0.0, 12.0),
            "side" => named(90.0, 12.0),
            "top" => named(0.0, 80.0),
            "three-quarter" | "34" => named(35.0, 20.0),
            other => {
                let parts: Vec<&str> = other.split(',').map(str::trim).collect();
                let numbers: Option<Vec<f32>> = parts
                    .iter()
                    .map(|p| p.parse::<f32>().ok().filter(|x| x.is_finite()))
                    .collect();
                match numbers.as_deref() {
                    Some([yaw, pitch]) if pitch.abs() <= 85.0 => named(*yaw, *pitch),
                    _ => Err(format!(
                        "'{s}' is not front, side, top, three-quarter or YAW,PITCH in degrees (|pitch| <= 85)"
                    )),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_pass_through_the_points_they_project_from() {
        let camera = OrbitCamera {
            yaw: 0.6,
            pitch: 0.3,
            ..Default::default()
        };
        let size = Vec2::new(320.0, 240.0);
        let p = Vec3::new(0.3, 1.2, -0.4);
        let pixel = camera.project(p, size).unwrap();
        let (origin, dir) = camera.ray(pixel, size);
        let closest = origin + dir * (p - origin).dot(dir);
        assert!((closest - p).length() < 1e-3, "{closest} vs {p}");
        assert!(
            camera
                .project(camera.target, size)
                .unwrap()
                .abs_diff_eq(size * 0.5, 1e-3)
        );
    }

    #[test]
    fn orbit_pan_and_zoom_keep_the_camera_sane() {
        let mut camera = OrbitCamera::default();
        camera.orbit(0.5, 10.0);
        assert!(camera.pitch <= MAX_PITCH);
        camera.orbit(f32::NAN, 0.0);
        assert!(camera.yaw.is_finite());
        let before = camera.target;
        camera.pan(Vec2::new(100.0, 0.0), 400.0);
        assert!((camera.target - before).length() > 0.1);
        camera.zoom(0.5);
        assert!(camera.distance < 5.0);
        camera.zoom(-1.0);
        assert!(camera.distance > 0.0);
        camera.fit(
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(1.0, 2.0, 1.0),
            16.0 / 9.0,
        );
        for corner in [Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0)] {
            let p = camera.project(corner, Vec2::new(160.0, 90.0)).unwrap();
            assert!(p.x > -1.0 && p.x < 161.0 && p.y > -1.0 && p.y < 91.0, "{p}");
        }
        assert_eq!("side".parse::<CameraAngles>().unwrap().yaw_deg, 90.0);
        assert!("10,95".parse::<CameraAngles>().is_err());
        assert!("sideways".parse::<CameraAngles>().is_err());
    }
}
