//! The timeline under the viewport: frames after the history from 0 to the last keypose, the
//! keyposes as markers (click to select, drag to retime), chunk boundaries, how far generation
//! has reached, and the playhead (click or drag on the bar to scrub).

use egui::{Color32, Pos2, Rect, Sense, Stroke, vec2};

const HEIGHT: f32 = 46.0;
const MARKER_GRAB: f32 = 7.0;

/// What the timeline shows.
#[derive(Debug)]
pub struct TimelineView<'a> {
    /// The last frame of the timeline.
    pub end: usize,
    pub keys: Vec<usize>,
    pub selected: Option<usize>,
    /// First generated frame index of each chunk received (index i is frame i + 1).
    pub chunk_starts: &'a [usize],
    /// Generated frames received for the current revision.
    pub generated: usize,
    pub complete: bool,
    pub fallback: bool,
}

/// A marker drag in progress (which keypose, and the frame it would move to), and where the
/// bar was last drawn.
#[derive(Clone, Copy, Debug, Default)]
pub struct TimelineState {
    dragging: Option<(usize, usize)>,
    bar: Option<Rect>,
}

impl TimelineState {
    /// The bar's rectangle when last drawn: frame 0 at its left edge, the end at its right.
    pub fn bar(&self) -> Option<Rect> {
        self.bar
    }
}

/// What the user did on the timeline this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TimelineAction {
    pub select: Option<usize>,
    /// (keypose, new frame), when a marker drag ends somewhere new.
    pub retime: Option<(usize, usize)>,
}

/// The x position of `frame` in `rect` for a timeline ending at `end`, and back.
fn x_of(rect: Rect, end: usize, frame: f32) -> f32 {
    rect.left() + rect.width() * frame / end.max(1) as f32
}

fn frame_of(rect: Rect, end: usize, x: f32) -> f32 {
    ((x - rect.left()) / rect.width().max(1.0) * end.max(1) as f32).clamp(0.0, end as f32)
}

pub fn show(
    ui: &mut egui::Ui,
    view: &TimelineView<'_>,
    state: &mut TimelineState,
    playhead: &mut f32,
) -> TimelineAction {
    let mut action = TimelineAction::default();
    let (rect, response) =
        ui.allocate_exact_size(vec2(ui.available_width(), HEIGHT), Sense::click_and_drag());
    let response =
        response.on_hover_text("timeline: click to scrub, drag a keypose marker to retime");
    let bar = Rect::from_min_max(
        Pos2::new(rect.left() + 8.0, rect.top() + 14.0),
        Pos2::new(rect.right() - 8.0, rect.bottom() - 10.0),
    );
    state.bar = Some(bar);
    let painter = ui.painter_at(rect);
    let visuals = ui.visuals();
    painter.rect_filled(bar, 2.0, visuals.extreme_bg_color);

    // Generated so far: a band from the start; green when complete, amber for the fallback.
    let reached = x_of(bar, view.end, view.generated as f32);
    let band = if view.fallback {
        Color32::from_rgb(230, 160, 40)
    } else if view.complete {
        Color32::from_rgb(120, 190, 120)
    } else {
        Color32::from_rgb(120, 160, 220)
    };
    painter.rect_filled(
        Rect::from_min_max(bar.min, Pos2::new(reached.min(bar.right()), bar.max.y)),
        2.0,
        band.gamma_multiply(0.6),
    );
    for &start in view.chunk_starts {
        let x = x_of(bar, view.end, start as f32);
        painter.line_segment(
            [Pos2::new(x, bar.top()), Pos2::new(x, bar.bottom())],
            Stroke::new(1.0, visuals.weak_text_color()),
        );
    }
    // Frame labels every second at 30 fps.
    let step = if view.end > 600 { 150 } else { 30 };
    for f in (0..=view.end).step_by(step) {
        let x = x_of(bar, view.end, f as f32);
        painter.text(
            Pos2::new(x, rect.bottom()),
            egui::Align2::CENTER_BOTTOM,
            f.to_string(),
            egui::FontId::proportional(9.0),
            visuals.weak_text_color(),
        );
    }

    // Keypose markers; a marker being dragged is drawn where it would go.
    let pointer = response.interact_pointer_pos();
    // The marker is the one under the press, not under the pointer when the drag is recognised
    // (a quick drag is already several pixels on by then).
    let pressed_at = ui.input(|i| i.pointer.press_origin()).or(pointer);
    if response.drag_started()
        && let Some(p) = pressed_at
    {
        state.dragging = view
            .keys
            .iter()
            .enumerate()
            .map(|(k, &f)| (k, (x_of(bar, view.end, f as f32) - p.x).abs()))
            .filter(|(_, d)| *d <= MARKER_GRAB)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| (k, view.keys[k]));
    }
    if let (Some((key, _)), Some(p)) = (state.dragging, pointer) {
        let frame = frame_of(bar, view.end, p.x).round().max(1.0) as usize;
        state.dragging = Some((key, frame));
    }
    if response.drag_stopped()
        && let Some((key, frame)) = state.dragging.take()
    {
        action.select = Some(key);
        if view.keys.get(key) != Some(&frame) {
            action.retime = Some((key, frame));
        }
    } else if state.dragging.is_none()
        && (response.clicked() || response.dragged())
        && let Some(p) = pointer
    {
        *playhead = frame_of(bar, view.end, p.x);
        if response.clicked() {
            action.select = view
                .keys
                .iter()
                .position(|&f| (x_of(bar, view.end, f as f32) - p.x).abs() <= MARKER_GRAB);
        }
    }
    for (k, &f) in view.keys.iter().enumerate() {
        let f = match state.dragging {
            Some((key, to)) if key == k => to,
            _ => f,
        };
        let x = x_of(bar, view.end, f as f32);
        let selected = view.selected == Some(k);
        let color = if selected {
            Color32::from_rgb(255, 200, 40)
        } else {
            visuals.strong_text_color()
        };
        let top = Pos2::new(x, bar.top() - 2.0);
        painter.add(egui::Shape::convex_polygon(
            vec![
                top,
                Pos2::new(x - 5.0, top.y - 8.0),
                Pos2::new(x + 5.0, top.y - 8.0),
            ],
            color,
            Stroke::NONE,
        ));
        painter.line_segment(
            [top, Pos2::new(x, bar.bottom())],
            Stroke::new(if selected { 2.0 } else { 1.0 }, color),
        );
    }
    let x = x_of(bar, view.end, *playhead);
    painter.line_segment(
        [Pos2::new(x, rect.top()), Pos2::new(x, bar.bottom() + 2.0)],
        Stroke::new(2.0, Color32::from_rgb(220, 40, 40)),
    );
    action
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_and_positions_map_back_and_forth() {
        let rect = Rect::from_min_max(Pos2::new(10.0, 0.0), Pos2::new(310.0, 20.0));
        assert_eq!(x_of(rect, 60, 30.0), 160.0);
        assert_eq!(frame_of(rect, 60, 160.0), 30.0);
        assert_eq!(frame_of(rect, 60, 0.0), 0.0);
        assert_eq!(frame_of(rect, 60, 999.0), 60.0);
    }
}
