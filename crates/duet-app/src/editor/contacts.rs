//! Contacts in the editor: one character's hand, foot or head held to a point on the other
//! over a span of frames ([`SceneContact`]), which the inference holds on the frames it makes.
//!
//! - "Add contact" (in the Pose tools) holds the posed character's selected joint to the
//!   nearest point of the partner's body (its nearest capsule, as the inference models the
//!   body) on the pose shown at the playhead, over [`DEFAULT_SPAN`] frames about it.
//! - The keyposes offer contacts: an end joint within [`OFFER_GAP_M`] of a part of the partner
//!   at two or more consecutive keyposes is offered as a contact over those keyposes' frames.
//! - The viewport draws each contact of the playhead's frame as a line from the held joint to
//!   its point, green when held ([`HELD_M`]), orange or red when not; the timeline draws each as
//!   a bar whose ends drag to retime it. The side panel lists the contacts and the offers.
//!
//! Every change is one [`SceneEdit`], so undo and redo treat it as any other edit.

use duet_engine::scene::{MAX_CONTACT_OFFSET_M, SceneContact, SceneEdit};
use duet_motion::body::{BodyModel, BodyPart, Capsule, classify};
use duet_motion::features::{Frame, JointFeature};
use duet_motion::separation::HeldContact;
use egui::{Color32, Ui};
use glam::Vec3;

use super::app::EditorApp;
use super::gizmo;
use super::timeline::ContactBar;

/// Frames a new contact lasts, centred on the frame it is added at.
pub const DEFAULT_SPAN: usize = 30;
/// A contact is held on a frame when its joint is this close to its point (m).
pub const HELD_M: f32 = 0.01;
/// Beyond this far from its point (m) a contact's marker is red rather than orange.
pub const FAR_M: f32 = 0.05;
/// Two parts this close (m, surface to surface, or overlapping) at consecutive keyposes are
/// offered as a contact.
pub const OFFER_GAP_M: f32 = 0.05;

/// A marker's colour when its contact is held.
pub const HELD_COLOUR: Color32 = Color32::from_rgb(60, 200, 90);
/// A marker's colour when its joint is off its point by up to [`FAR_M`].
pub const OFF_COLOUR: Color32 = Color32::from_rgb(245, 150, 30);
/// A marker's colour when its joint is further off its point.
pub const FAR_COLOUR: Color32 = Color32::from_rgb(230, 50, 40);

/// "A" or "B".
fn name_of(character: usize) -> &'static str {
    if character == 0 { "A" } else { "B" }
}

/// Whether a joint (by name) is one a contact can hold: a hand, a foot or the head.
pub fn is_end(name: &str) -> bool {
    matches!(
        classify(name),
        BodyPart::Hand | BodyPart::Foot | BodyPart::Head
    )
}

/// The frames of a new contact about `centre`: [`DEFAULT_SPAN`] frames, moved and cut to lie
/// within 1..=`end` (the last keypose's frame). `None` when there is no frame to hold (`end`
/// 0).
pub fn default_range(centre: usize, end: usize) -> Option<(usize, usize)> {
    if end == 0 {
        return None;
    }
    let half = DEFAULT_SPAN / 2;
    let first = centre.saturating_sub(half).max(1);
    let last = (first + DEFAULT_SPAN).min(end);
    let first = last.saturating_sub(DEFAULT_SPAN).max(1);
    Some((first, last))
}

/// The point of a capsule's surface nearest `p`, and how far `p` is outside it (negative
/// inside).
pub fn surface_point(capsule: &Capsule, p: Vec3) -> (Vec3, f32) {
    let d = capsule.b - capsule.a;
    let t = ((p - capsule.a).dot(d) / d.length_squared().max(1e-12)).clamp(0.0, 1.0);
    let on_axis = capsule.axis_at(t);
    let out = (p - on_axis)
        .try_normalize()
        .unwrap_or_else(|| d.any_orthonormal_vector());
    let radius = capsule.radius_at(t);
    (on_axis + out * radius, p.distance(on_axis) - radius)
}

/// The nearest point of a body to `p`: the joint whose capsule it is on (the capsule's owner),
/// the point on that capsule's surface, and how far `p` is from it (negative inside). `None`
/// for a frame that does not fit the model.
pub fn nearest_on_body(
    model: &BodyModel,
    frame: &[JointFeature],
    p: Vec3,
) -> Option<(usize, Vec3, f32)> {
    let capsules = model.capsules(frame);
    if capsules.len() != model.pieces().len() || !p.is_finite() {
        return None;
    }
    model
        .pieces()
        .iter()
        .zip(&capsules)
        .map(|(piece, capsule)| {
            let (point, distance) = surface_point(capsule, p);
            (piece.owner, point, distance)
        })
        .filter(|(_, point, distance)| point.is_finite() && distance.is_finite())
        .min_by(|a, b| a.2.total_cmp(&b.2))
}

/// `point` in `joint`'s own axes: what a contact's offset holds.
pub fn offset_in(joint: &JointFeature, point: Vec3) -> Vec3 {
    joint.rotation().inverse() * (point - joint.position)
}

/// The gap between joint `a`'s part of one body and joint `b`'s part of the other (m, surface
/// to surface, negative where they overlap): the nearest pair of their capsules. `None` when
/// either joint owns no capsule.
fn part_gap(model: &BodyModel, capsules: [&[Capsule]; 2], (a, b): (usize, usize)) -> Option<f32> {
    let owned = |side: usize, joint: usize| {
        model
            .pieces()
            .iter()
            .zip(capsules[side])
            .filter(move |(piece, _)| piece.owner == joint)
            .map(|(_, capsule)| capsule)
    };
    owned(0, a)
        .flat_map(|ca| owned(1, b).map(move |cb| -duet_motion::body::overlap(ca, cb).0))
        .filter(|gap| gap.is_finite())
        .min_by(f32::total_cmp)
}

/// A contact the keyposes suggest.
#[derive(Clone, Debug, PartialEq)]
pub struct Offer {
    /// The contact "Add" puts in the scene.
    pub contact: SceneContact,
    /// The widest gap between the two parts at the keyposes it spans (m).
    pub gap: f32,
}

impl Offer {
    /// "A's RightHand holds B's LeftHand, frames 45–95".
    pub fn describe(&self) -> String {
        let c = &self.contact;
        format!(
            "{}'s {} holds {}'s {}, frames {}–{}",
            name_of(c.character),
            c.joint,
            name_of(1 - c.character.min(1)),
            c.partner_joint,
            c.first,
            c.last
        )
    }
}

/// The contacts keyposes offer: for each hand, foot and head of either character, the part of
/// the partner it comes within [`OFFER_GAP_M`] of at two or more consecutive keyposes, over
/// those keyposes' frames (the nearest part where several are). The point held is where the
/// joint stands relative to the partner joint at those keyposes (their mean), so holding it
/// keeps the keyposes as posed. A pair of ends (hand to hand) is offered once, A holding B;
/// what `existing` already holds over those frames (either way round) is not offered.
///
/// `keys`: each keypose's frame and both characters' poses as shown; `names`: the joints.
pub fn offers(
    model: &BodyModel,
    names: &[String],
    keys: &[(usize, [Frame; 2])],
    existing: &[SceneContact],
) -> Vec<Offer> {
    // Capsules per keypose and character, in the model's piece order.
    let Some(capsules): Option<Vec<[Vec<Capsule>; 2]>> = keys
        .iter()
        .map(|(_, poses)| {
            let both = [model.capsules(&poses[0]), model.capsules(&poses[1])];
            both.iter()
                .all(|c| c.len() == model.pieces().len())
                .then_some(both)
        })
        .collect()
    else {
        return Vec::new();
    };
    let mut owners: Vec<usize> = model.pieces().iter().map(|p| p.owner).collect();
    owners.sort_unstable();
    owners.dedup();
    let ends: Vec<usize> = owners
        .iter()
        .copied()
        .filter(|&j| names.get(j).is_some_and(|n| is_end(n)))
        .collect();
    let mut found: Vec<Candidate> = Vec::new();
    for c in 0..2 {
        for &joint in &ends {
            for &partner in &owners {
                let gaps: Vec<Option<f32>> = capsules
                    .iter()
                    .map(|both| {
                        part_gap(model, [&both[c], &both[1 - c]], (joint, partner))
                            .filter(|g| *g <= OFFER_GAP_M)
                    })
                    .collect();
                for run in runs(&gaps) {
                    let held = (c, joint);
                    let partner = (1 - c, partner);
                    if let Some(offer) = offer_over(names, keys, &gaps, run, held, partner) {
                        found.push(Candidate {
                            offer,
                            held,
                            partner,
                        });
                    }
                }
            }
        }
    }
    // The nearest first; a joint already offered over overlapping frames is not offered again,
    // nor the same two ends the other way round.
    found.sort_by(|a, b| a.offer.gap.total_cmp(&b.offer.gap));
    let spans_meet = |a: &SceneContact, b: &SceneContact| a.first <= b.last && b.first <= a.last;
    let mut chosen: Vec<Candidate> = Vec::new();
    for candidate in found {
        let contact = &candidate.offer.contact;
        let taken = chosen.iter().any(|o| {
            spans_meet(&o.offer.contact, contact)
                && (o.held == candidate.held
                    || (o.held == candidate.partner && o.partner == candidate.held))
        });
        // Already held over those frames: this joint, or the same two ends the other way.
        let exists = existing.iter().any(|e| {
            let same = e.character == contact.character && e.joint == contact.joint;
            let reverse = e.character != contact.character
                && e.joint == contact.partner_joint
                && e.partner_joint == contact.joint;
            (same || reverse) && spans_meet(e, contact)
        });
        if !taken && !exists {
            chosen.push(candidate);
        }
    }
    let mut offers: Vec<Offer> = chosen.into_iter().map(|c| c.offer).collect();
    offers.sort_by(|a, b| {
        let key = |o: &Offer| {
            (
                o.contact.first,
                o.contact.character,
                o.contact.joint.clone(),
            )
        };
        key(a).cmp(&key(b))
    });
    offers
}

/// An offer, with the (character, joint) it holds and the one it holds it to.
struct Candidate {
    offer: Offer,
    held: (usize, usize),
    partner: (usize, usize),
}

/// The runs of two or more consecutive `Some`s (indices, both ends included).
fn runs(gaps: &[Option<f32>]) -> Vec<std::ops::RangeInclusive<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for i in 0..=gaps.len() {
        match (start, gaps.get(i).is_some_and(Option::is_some)) {
            (None, true) => start = Some(i),
            (Some(s), false) => {
                if i - s >= 2 {
                    out.push(s..=i - 1);
                }
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// The offer of `held` (character, joint) held to `partner` over the keyposes `run`: the
/// point where the joint stands relative to the partner joint there (their mean). `None` where
/// a pose lacks the joints or the point is further from the partner joint than a contact's may
/// be.
fn offer_over(
    names: &[String],
    keys: &[(usize, [Frame; 2])],
    gaps: &[Option<f32>],
    run: std::ops::RangeInclusive<usize>,
    (c, joint): (usize, usize),
    (_, partner): (usize, usize),
) -> Option<Offer> {
    let offsets: Vec<Vec3> = run
        .clone()
        .map(|i| {
            let poses = &keys.get(i)?.1;
            let at = poses[c].get(joint)?.position;
            Some(offset_in(poses[1 - c].get(partner)?, at))
        })
        .collect::<Option<_>>()?;
    let offset = offsets.iter().sum::<Vec3>() / offsets.len().max(1) as f32;
    if offsets.is_empty() || !offset.is_finite() || offset.length() > MAX_CONTACT_OFFSET_M {
        return None;
    }
    let gap = run
        .clone()
        .filter_map(|i| gaps.get(i).copied().flatten())
        .fold(f32::NEG_INFINITY, f32::max);
    Some(Offer {
        contact: SceneContact {
            character: c,
            joint: names.get(joint)?.clone(),
            partner_joint: names.get(partner)?.clone(),
            offset: offset.to_array(),
            first: keys.get(*run.start())?.0,
            last: keys.get(*run.end())?.0,
        },
        gap,
    })
}

/// A contact as the viewport draws it on the shown frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Marker {
    /// The contact's index in the scene.
    pub index: usize,
    /// The held joint (world).
    pub from: Vec3,
    /// The point it is held to (world).
    pub to: Vec3,
}

impl Marker {
    /// How far the joint is from its point (m).
    pub fn distance(&self) -> f32 {
        self.from.distance(self.to)
    }

    /// Whether the contact holds on the shown frame (within [`HELD_M`]).
    pub fn is_held(&self) -> bool {
        self.distance() <= HELD_M
    }

    /// Green when held, orange when a little off, red when far off.
    pub fn colour(&self) -> Color32 {
        let d = self.distance();
        if d <= HELD_M {
            HELD_COLOUR
        } else if d <= FAR_M {
            OFF_COLOUR
        } else {
            FAR_COLOUR
        }
    }
}

impl EditorApp {
    /// The poses "Add contact" measures on, the frame its span centres on and what they are:
    /// the keypose whose frame the playhead is on, else the motion shown at the playhead, else
    /// the selected keypose.
    fn contact_source(&self) -> Option<([Frame; 2], usize, String)> {
        let scene = self.doc.scene();
        let t = self.playback.frame();
        let keypose = |k: usize| -> Option<([Frame; 2], usize, String)> {
            let frame = scene.keyposes.get(k)?.frame;
            Some((
                [scene.keypose_world(k, 0), scene.keypose_world(k, 1)],
                frame,
                format!("keypose {} (frame {frame})", k + 1),
            ))
        };
        if let Some(k) = scene.keyposes.iter().position(|k| k.frame == t) {
            return keypose(k);
        }
        if let (Some(a), Some(b)) = (self.frame_at(0, t), self.frame_at(1, t)) {
            let what = if t == 0 {
                "the last frame of the history".to_owned()
            } else {
                format!("the in-between at frame {t}")
            };
            return Some(([a, b], t, what));
        }
        keypose(self.selection.key?)
    }

    /// "Add contact": holds the posed character's selected joint (a hand, foot or head) to the
    /// nearest point of the partner's body on the pose at the playhead, over
    /// [`DEFAULT_SPAN`] frames about it. One edit; false (and the status line says why) when
    /// refused.
    pub fn add_contact(&mut self) -> bool {
        match self.contact_from_selection() {
            Ok((contact, gap, source)) => {
                let what = contact.describe();
                let (first, last) = (contact.first, contact.last);
                let apart = 100.0 * gap.max(0.0);
                if self.edit(SceneEdit::AddContact(contact)) {
                    self.set_info(format!(
                        "added the contact {what}, frames {first}–{last} ({apart:.1} cm apart \
                         on {source})"
                    ));
                    return true;
                }
                false
            }
            Err(why) => {
                self.set_error(format!("cannot add a contact: {why}"));
                false
            }
        }
    }

    /// The contact "Add contact" would add, how far apart its two ends are now (m) and what it
    /// was measured on; else why there is none.
    fn contact_from_selection(&self) -> Result<(SceneContact, f32, String), String> {
        let scene = self.doc.scene();
        let character = match self.selection.who {
            duet_engine::scene::Who::A => 0,
            duet_engine::scene::Who::B => 1,
            duet_engine::scene::Who::Both => {
                return Err("choose A or B, whose hand, foot or head is held".to_owned());
            }
        };
        let Some(joint) = self.selection.joint else {
            return Err(format!(
                "select {}'s hand, foot or head to hold (in the Pose joint list or by clicking it)",
                name_of(character)
            ));
        };
        let name = scene
            .joints
            .get(joint)
            .ok_or_else(|| format!("there is no joint {joint}"))?;
        if !is_end(name) {
            return Err(format!(
                "{}'s {name} is not a hand, foot or head, which is what a contact holds",
                name_of(character)
            ));
        }
        let rig = self
            .rig
            .as_ref()
            .ok_or_else(|| "no model is loaded yet".to_owned())?;
        let end = scene.keyposes.last().map_or(0, |k| k.frame);
        let (frames, centre, source) = self
            .contact_source()
            .ok_or_else(|| "there is no pose to measure on yet".to_owned())?;
        let (first, last) = default_range(centre.max(1), end).ok_or_else(|| {
            "add a keypose first: a contact lasts over keyposed frames".to_owned()
        })?;
        let held = frames[character]
            .get(joint)
            .map(|f| f.position)
            .ok_or_else(|| "the pose has no such joint".to_owned())?;
        let partner = &frames[1 - character];
        let (owner, point, gap) = nearest_on_body(rig.bodies.model(), partner, held)
            .ok_or_else(|| format!("{}'s body is not in the pose", name_of(1 - character)))?;
        let partner_name = scene
            .joints
            .get(owner)
            .ok_or_else(|| format!("there is no joint {owner}"))?;
        let offset = partner
            .get(owner)
            .map(|f| offset_in(f, point))
            .filter(|o| o.is_finite())
            .ok_or_else(|| format!("{partner_name} has no finite pose"))?;
        Ok((
            SceneContact {
                character,
                joint: name.clone(),
                partner_joint: partner_name.clone(),
                offset: offset.to_array(),
                first,
                last,
            },
            gap,
            source,
        ))
    }

    /// Removes contact `index`: one edit.
    pub fn remove_contact(&mut self, index: usize) -> bool {
        self.edit(SceneEdit::RemoveContact { index })
    }

    /// The contacts the keyposes offer ([`offers`]); none before a model is loaded.
    pub fn contact_offers(&self) -> Vec<Offer> {
        let Some(rig) = &self.rig else {
            return Vec::new();
        };
        let scene = self.doc.scene();
        let keys: Vec<(usize, [Frame; 2])> = scene
            .keyposes
            .iter()
            .map(|k| k.frame)
            .zip(self.keypose_frames())
            .collect();
        offers(rig.bodies.model(), &scene.joints, &keys, &scene.contacts)
    }

    /// Adds offer `i` of [`Self::contact_offers`]: one edit.
    pub fn take_offer(&mut self, i: usize) -> bool {
        let Some(offer) = self.contact_offers().into_iter().nth(i) else {
            return false;
        };
        let what = offer.describe();
        if self.edit(SceneEdit::AddContact(offer.contact)) {
            self.set_info(format!("added the offered contact: {what}"));
            return true;
        }
        false
    }

    /// The contacts on timeline frame `t` as the viewport draws them on the motion shown there.
    pub fn contact_markers_at(&self, t: usize) -> Vec<Marker> {
        let (Some(rig), Some(a), Some(b)) = (&self.rig, self.frame_at(0, t), self.frame_at(1, t))
        else {
            return Vec::new();
        };
        let frames = [a, b];
        let scene = self.doc.scene();
        let index = |name: &str| scene.joints.iter().position(|j| j == name);
        scene
            .contacts
            .iter()
            .enumerate()
            .filter(|(_, c)| c.first <= t && t <= c.last && c.character <= 1)
            .filter_map(|(i, c)| {
                let held = HeldContact {
                    character: c.character,
                    joint: index(&c.joint)?,
                    partner_joint: index(&c.partner_joint)?,
                    offset: Vec3::from(c.offset),
                };
                let from = frames[c.character].get(held.joint)?.position;
                let to = rig.bodies.contact_target(&held, &frames[1 - c.character])?;
                from.is_finite().then_some(Marker { index: i, from, to })
            })
            .collect()
    }

    /// Draws the playhead frame's contacts over the viewport `rect`: a line from the held joint
    /// to its point, a dot on the joint, a ring on the point and how far apart they are.
    pub(super) fn paint_contacts(&self, painter: &egui::Painter, rect: egui::Rect) {
        let camera = self.camera();
        let to_screen = gizmo::screen_mapper(&camera, rect);
        // Labels already placed: a label that would cover one goes below it.
        let mut placed: Vec<egui::Rect> = Vec::new();
        for marker in self.contact_markers_at(self.playback.frame()) {
            let (Some(from), Some(to)) = (to_screen(marker.from), to_screen(marker.to)) else {
                continue;
            };
            let colour = marker.colour();
            painter.line_segment([from, to], egui::Stroke::new(3.0, colour));
            painter.circle_filled(from, 4.5, colour);
            painter.circle_stroke(to, 6.0, egui::Stroke::new(2.5, colour));
            let text = if marker.is_held() {
                format!("contact {}: held", marker.index + 1)
            } else {
                format!(
                    "contact {}: {:.1} cm off",
                    marker.index + 1,
                    100.0 * marker.distance()
                )
            };
            let galley = painter.layout_no_wrap(text, egui::FontId::proportional(12.0), colour);
            let mut back = egui::Rect::from_min_size(
                to + egui::vec2(10.0, -8.0 - galley.size().y),
                galley.size(),
            )
            .expand(3.0);
            while let Some(below) = placed.iter().find(|r| r.intersects(back)) {
                back = back.translate(egui::vec2(0.0, below.bottom() - back.top() + 2.0));
            }
            placed.push(back);
            painter.rect_filled(back, 3.0, Color32::from_black_alpha(170));
            painter.galley(back.min + egui::vec2(3.0, 3.0), galley, colour);
        }
    }

    /// The timeline's bar of each contact.
    pub(super) fn contact_bars(&self) -> Vec<ContactBar> {
        self.doc
            .scene()
            .contacts
            .iter()
            .map(|c| ContactBar {
                first: c.first,
                last: c.last,
                label: format!(
                    "{} {} to {} {}",
                    name_of(c.character),
                    c.joint,
                    name_of(1 - c.character.min(1)),
                    c.partner_joint
                ),
                colour: super::rig::egui_color(duet_render::colors::character(
                    c.character.min(1),
                    true,
                )),
            })
            .collect()
    }

    /// Moves contact `index` to `first..=last` (a drag of one of its ends on the timeline):
    /// one edit.
    pub(super) fn retime_contact(&mut self, index: usize, first: usize, last: usize) {
        if self.edit(SceneEdit::RetimeContact { index, first, last }) {
            self.set_info(format!(
                "contact {} now holds frames {first}–{last}",
                index + 1
            ));
        }
    }

    /// The status line's word on keyposes whose characters overlap, as the track reports them:
    /// "keypose 2 (frame 95): A and B overlap by 4.1 cm — keyposes are kept as posed".
    pub fn overlap_note(&self) -> Option<String> {
        let overlapping = self.track.overlapping();
        if overlapping.is_empty() {
            return None;
        }
        let keys = &self.doc.scene().keyposes;
        let parts: Vec<String> = overlapping
            .iter()
            .map(|&(k, depth)| {
                let at = keys
                    .get(k)
                    .map_or(String::new(), |key| format!(" (frame {})", key.frame));
                format!(
                    "keypose {}{at}: A and B overlap by {:.1} cm",
                    k + 1,
                    100.0 * depth
                )
            })
            .collect();
        Some(format!("{} — keyposes are kept as posed", parts.join("; ")))
    }

    /// The Pose tools' "Add contact" button (see [`Self::add_contact`]).
    pub(super) fn add_contact_button(&mut self, ui: &mut Ui) {
        let hint = match self
            .selection
            .joint
            .and_then(|j| self.doc.scene().joints.get(j))
        {
            Some(name) => format!(
                "hold {name} to the partner's nearest part as shown at the playhead, over \
                 {DEFAULT_SPAN} frames about it"
            ),
            None => "select a hand, foot or head to hold to the partner".to_owned(),
        };
        if ui.button("Add contact").on_hover_text(hint).clicked() {
            self.add_contact();
        }
    }

    /// The side panel's contacts, when there are any or the keyposes offer some: the scene's
    /// (each with Remove) and the offers (each with Add).
    pub(super) fn contacts_section(&mut self, ui: &mut Ui) {
        let listed: Vec<String> = self
            .doc
            .scene()
            .contacts
            .iter()
            .map(|c| format!("{}, frames {}–{}", c.describe(), c.first, c.last))
            .collect();
        let offers: Vec<String> = self.contact_offers().iter().map(Offer::describe).collect();
        if listed.is_empty() && offers.is_empty() {
            return;
        }
        ui.separator();
        ui.strong("Contacts");
        for (i, text) in listed.iter().enumerate() {
            ui.horizontal_wrapped(|ui| {
                ui.label(format!("{}. {text}", i + 1));
                if ui
                    .button(format!("Remove contact {}", i + 1))
                    .on_hover_text("one undo step")
                    .clicked()
                {
                    self.remove_contact(i);
                }
            });
        }
        for (i, text) in offers.iter().enumerate() {
            ui.horizontal_wrapped(|ui| {
                ui.label(format!("Offer: {text}"));
                if ui
                    .button("Add")
                    .on_hover_text(
                        "the two are together at these keyposes: hold them together between",
                    )
                    .clicked()
                {
                    self.take_offer(i);
                }
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_new_contact_spans_thirty_frames_within_the_scene() {
        assert_eq!(default_range(60, 150), Some((45, 75)));
        // Moved in from either end, cut where the scene is shorter.
        assert_eq!(default_range(3, 150), Some((1, 31)));
        assert_eq!(default_range(148, 150), Some((120, 150)));
        assert_eq!(default_range(10, 12), Some((1, 12)));
        assert_eq!(default_range(10, 0), None);
    }

    #[test]
    fn the_surface_point_is_on_the_capsule_nearest_the_point() {
        let capsule = Capsule {
            a: Vec3::ZERO,
            b: Vec3::new(0.0, 1.0, 0.0),
            ra: 0.1,
            rb: 0.1,
        };
        let (point, d) = surface_point(&capsule, Vec3::new(0.5, 0.5, 0.0));
        assert!(point.distance(Vec3::new(0.1, 0.5, 0.0)) < 1e-6, "{point}");
        assert!((d - 0.4).abs() < 1e-6);
        assert!(capsule.signed_distance(point).abs() < 1e-6);
        // From inside, out to the surface; beyond an end, on the end's cap.
        let (point, d) = surface_point(&capsule, Vec3::new(0.05, 0.2, 0.0));
        assert!(point.distance(Vec3::new(0.1, 0.2, 0.0)) < 1e-6 && d < 0.0);
        let (point, _) = surface_point(&capsule, Vec3::new(0.0, 2.0, 0.0));
        assert!(point.distance(Vec3::new(0.0, 1.1, 0.0)) < 1e-6, "{point}");
    }

    #[test]
    fn an_offset_in_a_joints_axes_is_where_the_inference_holds_the_contact() {
        let joint = JointFeature::from_transform(&duet_motion::Transform {
            translation: Vec3::new(1.0, 1.2, -0.5),
            rotation: glam::Quat::from_euler(glam::EulerRot::YXZ, 0.7, -0.3, 0.2),
        });
        let point = Vec3::new(1.1, 1.35, -0.42);
        let offset = offset_in(&joint, point);
        let back = joint.position + joint.rotation() * offset;
        assert!(back.distance(point) < 1e-5, "{back} vs {point}");
    }

    #[test]
    fn offers_span_two_or_more_consecutive_close_keyposes() {
        let (x, o) = (Some(0.01), None);
        assert_eq!(runs(&[x, x, o, x, o, x, x, x]), [0..=1, 5..=7]);
        assert!(runs(&[x, o, x]).is_empty());
        assert!(runs(&[]).is_empty());
    }

    #[test]
    fn markers_are_green_held_orange_near_and_red_far() {
        let at = |d: f32| Marker {
            index: 0,
            from: Vec3::ZERO,
            to: Vec3::new(d, 0.0, 0.0),
        };
        assert_eq!(at(0.005).colour(), HELD_COLOUR);
        assert!(at(0.005).is_held());
        assert_eq!(at(0.03).colour(), OFF_COLOUR);
        assert_eq!(at(0.3).colour(), FAR_COLOUR);
        assert!(!at(0.3).is_held());
    }
}
