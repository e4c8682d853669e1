//! What a joint is, read from its name, and how thick the body is there. Names of the common rigs
//! (Mixamo, CMU/Daz) are recognised; anything else is a generic limb.

/// The part of the body a joint stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyPart {
    Pelvis,
    Spine,
    Chest,
    Neck,
    Head,
    Clavicle,
    UpperArm,
    Forearm,
    Hand,
    /// Finger joints are covered by the fist.
    Finger,
    /// Eyes (CMU) carry no motion and would poke out of the head.
    Eye,
    Hip,
    Thigh,
    Shin,
    Foot,
    Toe,
    Other,
}

/// Classifies a joint by its name (case and any `mixamorig:`-style prefix ignored).
pub fn classify(name: &str) -> BodyPart {
    let bare = name.rsplit(':').next().unwrap_or(name).to_ascii_lowercase();
    let has = |s: &str| bare.contains(s);
    if ["thumb", "index", "middle", "ring", "pinky", "finger"]
        .iter()
        .any(|f| has(f))
    {
        BodyPart::Finger
    } else if has("eye") {
        BodyPart::Eye
    } else if has("head") {
        BodyPart::Head
    } else if has("neck") {
        BodyPart::Neck
    } else if has("forearm") {
        BodyPart::Forearm
    } else if has("hand") || has("wrist") {
        BodyPart::Hand
    } else if has("shoulder") || has("collar") || has("clavicle") {
        BodyPart::Clavicle
    } else if has("arm") || has("shldr") {
        BodyPart::UpperArm
    } else if has("upleg") || has("thigh") {
        BodyPart::Thigh
    } else if has("buttock") {
        BodyPart::Hip
    } else if has("toe") {
        BodyPart::Toe
    } else if has("foot") || has("ankle") {
        BodyPart::Foot
    } else if has("leg") || has("shin") || has("knee") || has("calf") {
        BodyPart::Shin
    } else if has("chest") || has("spine2") || has("spine3") {
        BodyPart::Chest
    } else if has("spine") || has("abdomen") {
        BodyPart::Spine
    } else if has("hip") || has("pelvis") || has("root") {
        BodyPart::Pelvis
    } else {
        BodyPart::Other
    }
}

impl BodyPart {
    /// Joints that get no shape of their own.
    pub fn is_skipped(self) -> bool {
        matches!(self, BodyPart::Finger | BodyPart::Eye)
    }

    /// A hand draws a fist instead of bones to its fingers; a head has no bones to its eyes.
    pub fn skips_child(self, child: BodyPart) -> bool {
        matches!(self, BodyPart::Hand | BodyPart::Head) || child.is_skipped()
    }

    /// Body radius at this joint for a 1.75 m adult, in metres.
    pub fn radius(self) -> f32 {
        match self {
            BodyPart::Pelvis => 0.11,
            BodyPart::Spine => 0.11,
            BodyPart::Chest => 0.12,
            BodyPart::Neck => 0.048,
            BodyPart::Head => 0.05,
            BodyPart::Clavicle => 0.055,
            BodyPart::UpperArm => 0.048,
            BodyPart::Forearm => 0.04,
            BodyPart::Hand => 0.032,
            BodyPart::Hip => 0.085,
            BodyPart::Thigh => 0.08,
            BodyPart::Shin => 0.055,
            BodyPart::Foot => 0.042,
            BodyPart::Toe => 0.032,
            BodyPart::Finger | BodyPart::Eye | BodyPart::Other => 0.035,
        }
    }

    /// Cross-section of bones starting here, as radius factors across (u, close to X) and
    /// front-to-back (v): the torso is wider than deep, limbs are round.
    pub fn cross_section(self) -> (f32, f32) {
        match self {
            BodyPart::Pelvis | BodyPart::Spine | BodyPart::Chest => (1.3, 0.8),
            _ => (1.0, 1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_of_both_rigs_are_recognised() {
        assert_eq!(classify("mixamorig:LeftForeArm"), BodyPart::Forearm);
        assert_eq!(classify("LeftArm"), BodyPart::UpperArm);
        assert_eq!(classify("LeftUpLeg"), BodyPart::Thigh);
        assert_eq!(classify("RightLeg"), BodyPart::Shin);
        assert_eq!(classify("RightToeBase"), BodyPart::Toe);
        assert_eq!(classify("LeftHandIndex2"), BodyPart::Finger);
        assert_eq!(classify("Spine2"), BodyPart::Chest);
        assert_eq!(classify("Hips"), BodyPart::Pelvis);
        assert_eq!(classify("lShldr"), BodyPart::UpperArm);
        assert_eq!(classify("rCollar"), BodyPart::Clavicle);
        assert_eq!(classify("lButtock"), BodyPart::Hip);
        assert_eq!(classify("rShin"), BodyPart::Shin);
        assert_eq!(classify("abdomen"), BodyPart::Spine);
        assert_eq!(classify("hip"), BodyPart::Pelvis);
        assert_eq!(classify("leftEye"), BodyPart::Eye);
        assert_eq!(classify("rThumb1"), BodyPart::Finger);
    }
}
