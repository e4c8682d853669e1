//! The timeline under the viewport: frames after the history from 0 to the last keypose, the
//! keyposes as markers (click to select, drag to retime), chunk boundaries, how far generation
//! has reached, the playhead (click or drag on the bar to scrub), and under the bar each contact
//! as a bar from its first to its last frame (drag an end to retime it).

use egui::{Color32, Pos2, Rect, Sense, Stroke, vec2};

const HEIGHT: f32 = 46.0;
const MARKER_GRAB: f32 = 7.0;
/// Height of one row of contact bars, and of the bar in it.
const CONTACT_ROW: f32 = 15.0;
const CONTACT_BAR: f32 = 12.0;
/// Contact bars share at most this many rows (one that fits nowhere goes in the last).
const MAX_CONTACT_ROWS: usize = 6;

/// A contact as the timeline draws it.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactBar {
    /// The contact's first and last frames (both held).
    pub first: usize,
    pub last: usize,
    /// Written in the bar where it fits ("A RightHand to B LeftHand").
    pub label: String,
    /// The held character's colour.
    pub colour: Color32,
}

/// Which end of a contact bar a drag holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum End {
    First,
    Last,
}

/// A contact end being dragged: the contact, the end, and the span it would have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct ContactDrag {
    index: usize,
    end: End,
    span: (usize, usize),
}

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
    /// The scene's contacts, in its order.
    pub contacts: Vec<ContactBar>,
    /// The last frame a contact may hold: the last keypose's.
    pub last_key: usize,
}

/// A marker drag in progress (which keypose, and the frame it would move to), a contact end's
/// drag, and where the bar and the contact bars were last drawn.
#[derive(Clone, Debug, Default)]
pub struct TimelineState {
    dragging: Option<(usize, usize)>,
    contact_drag: Option<ContactDrag>,
    bar: Option<Rect>,
    contact_bars: Vec<Rect>,
}

impl TimelineState {
    /// The bar's rectangle when last drawn: frame 0 at its left edge, the end at its right.
    pub fn bar(&self) -> Option<Rect> {
        self.bar
    }

    /// Contact `index`'s bar when last drawn (its left edge at its first frame, its right at
    /// its last).
    pub fn contact_bar(&self, index: usize) -> Option<Rect> {
        self.contact_bars.get(index).copied()
    }
}

/// What the user did on the timeline this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TimelineAction {
    pub select: Option<usize>,
    /// (keypose, new frame), when a marker drag ends somewhere new.
    pub retime: Option<(usize, usize)>,
    /// (contact, first, last), when a drag of a contact's end ends somewhere new.
    pub retime_contact: Option<(usize, usize, usize)>,
}

/// The x position of `frame` in `rect` for a timeline ending at `end`, and back.
fn x_of(rect: Rect, end: usize, frame: f32) -> f32 {
    rect.left() + rect.width() * frame / end.max(1) as f32
}

fn frame_of(rect: Rect, end: usize, x: f32) -> f32 {
    ((x - rect.left()) / rect.width().max(1.0) * end.max(1) as f32).clamp(0.0, end as f32)
}

/// The row of each contact bar: the first of [`MAX_CONTACT_ROWS`] rows where it meets no bar
/// already placed (the last row when none is free), and how many rows are used.
fn contact_rows(contacts: &[ContactBar]) -> (Vec<usize>, usize) {
    let mut taken: Vec<Vec<(usize, usize)>> = Vec::new();
    let rows: Vec<usize> = contacts
        .iter()
        .map(|c| {
            let free = taken.iter().position(|spans| {
                spans
                    .iter()
                    .all(|&(first, last)| c.last < first || last < c.first)
            });
            let row = match free {
                Some(row) => row,
                None if taken.len() < MAX_CONTACT_ROWS => {
                    taken.push(Vec::new());
                    taken.len() - 1
                }
                None => MAX_CONTACT_ROWS - 1,
            };
            taken[row].push((c.first, c.last));
            row
        })
        .collect();
    (rows, taken.len())
}

/// The span a contact would have with `end` dragged to `frame`: the first frame stays within
/// 1 and the last, the last within the first and `last_key`.
fn dragged_span(
    (first, last): (usize, usize),
    end: End,
    frame: usize,
    last_key: usize,
) -> (usize, usize) {
    match end {
        End::First => (frame.clamp(1, last.max(1)), last),
        End::Last => (first, frame.clamp(first, last_key.max(first))),
    }
}

pub fn show(
    ui: &mut egui::Ui,
    view: &TimelineView<'_>,
    state: &mut TimelineState,
    playhead: &mut f32,
) -> TimelineAction {
    let mut action = TimelineAction::default();
    let (rows, row_count) = contact_rows(&view.contacts);
    let contacts_height = if row_count == 0 {
        0.0
    } else {
        row_count as f32 * CONTACT_ROW + 4.0
    };
    let (whole, response) = ui.allocate_exact_size(
        vec2(ui.available_width(), HEIGHT + contacts_height),
        Sense::click_and_drag(),
    );
    let response = response.on_hover_text(
        "Timeline: click to scrub, drag a keypose marker to retime it, drag either end of a \
         contact's bar to retime the contact. The band shows how far the motion has been made \
         (blue while it streams, green when done, amber for the interpolation fallback); the \
         thin lines are where each 10-frame chunk from the network begins.",
    );
    let rect = Rect::from_min_size(whole.min, vec2(whole.width(), HEIGHT));
    let bar = Rect::from_min_max(
        Pos2::new(rect.left() + 8.0, rect.top() + 14.0),
        Pos2::new(rect.right() - 8.0, rect.bottom() - 10.0),
    );
    let row_rect = |row: usize| {
        let top = rect.bottom() + 2.0 + row as f32 * CONTACT_ROW;
        Rect::from_min_max(
            Pos2::new(bar.left(), top),
            Pos2::new(bar.right(), top + CONTACT_BAR),
        )
    };
    state.bar = Some(bar);
    let painter = ui.painter_at(whole);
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
    // A press in a contact row on (or just beside) a bar's end holds that end.
    if response.drag_started()
        && let Some(p) = pressed_at
    {
        state.contact_drag = view
            .contacts
            .iter()
            .enumerate()
            .filter(|(i, _)| {
                let row = row_rect(rows[*i]);
                p.y >= row.top() - 2.0 && p.y <= row.bottom() + 2.0
            })
            .flat_map(|(i, c)| {
                [(End::First, c.first), (End::Last, c.last)].map(|(end, frame)| {
                    let d = (x_of(bar, view.end, frame as f32) - p.x).abs();
                    (i, end, (c.first, c.last), d)
                })
            })
            .filter(|(.., d)| *d <= MARKER_GRAB)
            .min_by(|a, b| a.3.total_cmp(&b.3))
            .map(|(index, end, span, _)| ContactDrag { index, end, span });
    }
    if response.drag_started()
        && state.contact_drag.is_none()
        && let Some(p) = pressed_at
        && p.y <= rect.bottom()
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
    if let (Some(drag), Some(p)) = (state.contact_drag, pointer)
        && let Some(contact) = view.contacts.get(drag.index)
    {
        let frame = frame_of(bar, view.end, p.x).round() as usize;
        let span = dragged_span(
            (contact.first, contact.last),
            drag.end,
            frame,
            view.last_key,
        );
        state.contact_drag = Some(ContactDrag { span, ..drag });
    }
    if response.drag_stopped()
        && let Some(drag) = state.contact_drag.take()
    {
        let now = view.contacts.get(drag.index).map(|c| (c.first, c.last));
        if now.is_some_and(|now| now != drag.span) {
            action.retime_contact = Some((drag.index, drag.span.0, drag.span.1));
        }
    } else if response.drag_stopped()
        && let Some((key, frame)) = state.dragging.take()
    {
        action.select = Some(key);
        if view.keys.get(key) != Some(&frame) {
            action.retime = Some((key, frame));
        }
    } else if state.dragging.is_none()
        && state.contact_drag.is_none()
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
    // Contact bars, a bar being dragged where it would go; its ends are the handles.
    state.contact_bars.clear();
    for (i, contact) in view.contacts.iter().enumerate() {
        let (first, last) = match state.contact_drag {
            Some(drag) if drag.index == i => drag.span,
            _ => (contact.first, contact.last),
        };
        let row = row_rect(rows[i]);
        let span = Rect::from_min_max(
            Pos2::new(x_of(bar, view.end, first as f32), row.top()),
            Pos2::new(
                x_of(bar, view.end, last as f32).max(x_of(bar, view.end, first as f32) + 1.0),
                row.bottom(),
            ),
        );
        state.contact_bars.push(span);
        painter.rect_filled(span, 3.0, contact.colour.gamma_multiply(0.75));
        for x in [span.left(), span.right()] {
            painter.rect_filled(
                Rect::from_center_size(Pos2::new(x, span.center().y), vec2(4.0, CONTACT_BAR + 2.0)),
                1.0,
                visuals.strong_text_color(),
            );
        }
        let galley = painter.layout_no_wrap(
            contact.label.clone(),
            egui::FontId::proportional(10.0),
            Color32::WHITE,
        );
        if galley.size().x + 10.0 < span.width() {
            painter.galley(
                Pos2::new(span.left() + 5.0, span.center().y - galley.size().y * 0.5),
                galley,
                Color32::WHITE,
            );
        }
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

    fn contact(first: usize, last: usize) -> ContactBar {
        ContactBar {
            first,
            last,
            label: String::new(),
            colour: Color32::WHITE,
        }
    }

    #[test]
    fn contact_bars_share_a_row_where_they_do_not_meet() {
        let (rows, count) = contact_rows(&[
            contact(1, 30),
            contact(20, 40),
            contact(31, 60),
            contact(35, 50),
        ]);
        assert_eq!(rows, [0, 1, 0, 2]);
        assert_eq!(count, 3);
        let many: Vec<ContactBar> = (0..10).map(|_| contact(5, 10)).collect();
        let (rows, count) = contact_rows(&many);
        assert_eq!(count, MAX_CONTACT_ROWS);
        assert_eq!(rows[9], MAX_CONTACT_ROWS - 1);
        assert_eq!(contact_rows(&[]), (vec![], 0));
    }

    #[test]
    fn a_dragged_contact_end_stays_within_the_scene_and_its_other_end() {
        assert_eq!(dragged_span((20, 50), End::First, 10, 150), (10, 50));
        assert_eq!(dragged_span((20, 50), End::First, 0, 150), (1, 50));
        assert_eq!(dragged_span((20, 50), End::First, 70, 150), (50, 50));
        assert_eq!(dragged_span((20, 50), End::Last, 90, 150), (20, 90));
        assert_eq!(dragged_span((20, 50), End::Last, 400, 150), (20, 150));
        assert_eq!(dragged_span((20, 50), End::Last, 5, 150), (20, 20));
    }
}
