//! Skeleton construction: reordering with a kept remap, cycles, limits, rest pose, skins.

#![allow(clippy::needless_range_loop)] // tests index several parallel arrays by joint

use glam::{Affine3A, Quat, Vec3};
use sinew_anim::*;

#[test]
fn reorders_parents_before_children_and_keeps_remap() {
    // Input: 0 = "hand" (parent 2), 1 = "root", 2 = "arm" (parent 1), 3 = "head" (parent 1).
    let joints = vec![
        JointDef::new("hand", Some(2), Transform::from_translation(Vec3::X)),
        JointDef::new("root", None, Transform::from_translation(Vec3::Y)),
        JointDef::new("arm", Some(1), Transform::from_translation(Vec3::Z)),
        JointDef::new("head", Some(1), Transform::IDENTITY),
    ];
    let (sk, remap) = Skeleton::new(joints).unwrap();
    assert_eq!(sk.names(), &["root", "arm", "hand", "head"]);
    assert_eq!(sk.parents(), &[NO_PARENT, 0, 1, 0]);
    assert_eq!(remap.old_to_new, vec![2, 0, 1, 3]);
    assert_eq!(remap.new_to_old, vec![1, 2, 0, 3]);
    assert!(!remap.is_identity());
    for i in 0..sk.len() {
        if let Some(p) = sk.parent(i) {
            assert!(p < i);
        }
    }
    assert_eq!(sk.rest().translations[2], Vec3::X, "rest follows its joint");
    assert_eq!(sk.find("hand"), Some(2));
    let model = sk.rest_model();
    assert!(
        model[2]
            .translation
            .abs_diff_eq((Vec3::X + Vec3::Y + Vec3::Z).into(), 1e-6)
    );
}

#[test]
fn sorted_input_keeps_order() {
    let joints = (0..10)
        .map(|i| {
            JointDef::new(
                format!("{i}"),
                if i == 0 { None } else { Some(i / 2) },
                Transform::IDENTITY,
            )
        })
        .collect();
    let (_, remap) = Skeleton::new(joints).unwrap();
    assert!(remap.is_identity());
}

#[test]
fn cycles_and_bad_parents_are_errors() {
    let cyc = vec![
        JointDef::new("root", None, Transform::IDENTITY),
        JointDef::new("a", Some(2), Transform::IDENTITY),
        JointDef::new("b", Some(1), Transform::IDENTITY),
    ];
    assert!(matches!(Skeleton::new(cyc), Err(AnimError::Cycle { .. })));
    let selfp = vec![JointDef::new("a", Some(0), Transform::IDENTITY)];
    assert!(matches!(
        Skeleton::new(selfp),
        Err(AnimError::Cycle { joint: 0, .. })
    ));
    let oob = vec![
        JointDef::new("a", None, Transform::IDENTITY),
        JointDef::new("b", Some(7), Transform::IDENTITY),
    ];
    let e = Skeleton::new(oob).unwrap_err();
    assert_eq!(
        e,
        AnimError::ParentOutOfRange {
            joint: 1,
            name: "b".into(),
            parent: 7,
            count: 2
        }
    );
    assert!(e.to_string().contains("joint 1") && e.to_string().contains("\"b\""));
    let nan = vec![JointDef::new(
        "a",
        None,
        Transform::from_translation(Vec3::NAN),
    )];
    assert!(matches!(
        Skeleton::new(nan),
        Err(AnimError::BadRestTransform { joint: 0, .. })
    ));
}

#[test]
fn joint_limit() {
    let chain = |n: usize| {
        (0..n)
            .map(|i| JointDef::new("", i.checked_sub(1), Transform::IDENTITY))
            .collect::<Vec<_>>()
    };
    // Reversed input order: forces the full reordering path on 65535 joints.
    let mut rev = chain(MAX_JOINTS);
    rev.reverse();
    let n = rev.len();
    for (i, j) in rev.iter_mut().enumerate() {
        j.parent = if i == n - 1 { None } else { Some(i + 1) };
    }
    let (sk, remap) = Skeleton::new(rev).unwrap();
    assert_eq!(sk.len(), 65_535);
    assert_eq!(remap.old_to_new[n - 1], 0);
    assert!(matches!(
        Skeleton::new(chain(MAX_JOINTS + 1)),
        Err(AnimError::TooManyJoints { count: 65_536 })
    ));
}

#[test]
fn rest_rotation_normalised() {
    let (sk, _) = Skeleton::new(vec![JointDef::new(
        "a",
        None,
        Transform::new(Vec3::ZERO, Quat::from_xyzw(0.0, 0.0, 0.0, 2.0), Vec3::ONE),
    )])
    .unwrap();
    assert_eq!(sk.rest().rotations[0], Quat::IDENTITY);
}

#[test]
fn skins_validate_and_default_to_identity() {
    let (sk, _) = Skeleton::new(vec![
        JointDef::new("a", None, Transform::from_translation(Vec3::X)),
        JointDef::new("b", Some(0), Transform::from_translation(Vec3::Y)),
    ])
    .unwrap();
    let s = Skin::new(&sk, vec![1, 0, 1], vec![]).unwrap();
    assert_eq!(s.inverse_binds(), vec![Affine3A::IDENTITY; 3]);
    let s = Skin::new(&sk, vec![1, 0], vec![Affine3A::from_translation(Vec3::Z)]).unwrap();
    assert_eq!(s.inverse_binds()[1], Affine3A::IDENTITY);
    assert_eq!(
        Skin::new(&sk, vec![2], vec![]).unwrap_err(),
        AnimError::SkinJointOutOfRange {
            index: 0,
            joint: 2,
            count: 2
        }
    );
    assert!(matches!(
        Skin::new(&sk, vec![0], vec![Affine3A::IDENTITY; 2]),
        Err(AnimError::InverseBindCount { .. })
    ));
    let r = Skin::from_rest(&sk, vec![1]).unwrap();
    assert!(
        r.inverse_binds()[0]
            .translation
            .abs_diff_eq((-Vec3::X - Vec3::Y).into(), 1e-6)
    );
}

/// O(n²) reference for [`topological_order`]'s rule: repeatedly place the smallest unplaced
/// joint whose parent is placed.
fn reference_order(parents: &[Option<usize>]) -> Option<Vec<usize>> {
    let n = parents.len();
    let mut placed = vec![false; n];
    let mut order = Vec::new();
    while order.len() < n {
        let next = (0..n).find(|&j| !placed[j] && parents[j].is_none_or(|p| placed[p]))?;
        placed[next] = true;
        order.push(next);
    }
    Some(order)
}

#[test]
fn topological_order_keeps_siblings_and_roots_in_input_order() {
    // 0 = child of 2, 1 = root, 2 = root: roots keep their order, the child follows its parent.
    assert_eq!(
        topological_order(&[Some(2), None, None]).unwrap(),
        [1, 2, 0]
    );
    // The skeleton test's input: root, arm, hand, head.
    assert_eq!(
        topological_order(&[Some(2), None, Some(1), Some(1)]).unwrap(),
        [1, 2, 0, 3]
    );
    // Already topological: unchanged.
    assert_eq!(
        topological_order(&[None, Some(0), Some(0), Some(1)]).unwrap(),
        [0, 1, 2, 3]
    );
    assert_eq!(topological_order(&[]).unwrap(), Vec::<usize>::new());
}

#[test]
fn topological_order_names_the_cycle_and_bad_parents() {
    // 0 is a root, 1 → 3 → 2 → 1 is a cycle, 4 hangs below it: the smallest on the cycle is 1.
    assert_eq!(
        topological_order(&[None, Some(3), Some(1), Some(2), Some(2)]).unwrap_err(),
        AnimError::Cycle {
            joint: 1,
            name: String::new()
        }
    );
    assert_eq!(
        topological_order(&[Some(0)]).unwrap_err(),
        AnimError::Cycle {
            joint: 0,
            name: String::new()
        }
    );
    assert_eq!(
        topological_order(&[None, Some(5)]).unwrap_err(),
        AnimError::ParentOutOfRange {
            joint: 1,
            name: String::new(),
            parent: 5,
            count: 2
        }
    );
    // Skeleton::new names the joint.
    let cyc = vec![
        JointDef::new("root", None, Transform::IDENTITY),
        JointDef::new("a", Some(2), Transform::IDENTITY),
        JointDef::new("b", Some(1), Transform::IDENTITY),
    ];
    assert_eq!(
        Skeleton::new(cyc).unwrap_err(),
        AnimError::Cycle {
            joint: 1,
            name: "a".into()
        }
    );
}

proptest::proptest! {
    /// Random forests in random input order: the order is the reference rule's, every parent
    /// comes first, and the skeleton's remap agrees with it.
    #[test]
    fn topological_order_matches_the_reference(
        links in proptest::collection::vec(proptest::option::weighted(0.8, 0usize..1000), 1..60),
        perm_seed in 0u64..1000,
    ) {
        // Joint i's parent is a joint before it in a hidden order, then the labels are shuffled.
        let n = links.len();
        let mut label: Vec<usize> = (0..n).collect();
        let mut s = perm_seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        for i in (1..n).rev() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            label.swap(i, (s >> 33) as usize % (i + 1));
        }
        let mut parents = vec![None; n];
        for (i, l) in links.iter().enumerate() {
            parents[label[i]] = if i == 0 { None } else { l.map(|p| label[p % i]) };
        }
        let order = topological_order(&parents).unwrap();
        proptest::prop_assert_eq!(Some(order.clone()), reference_order(&parents));
        let mut pos = vec![0; n];
        for (k, &j) in order.iter().enumerate() {
            pos[j] = k;
        }
        for j in 0..n {
            if let Some(p) = parents[j] {
                proptest::prop_assert!(pos[p] < pos[j]);
            }
        }
        let defs = parents
            .iter()
            .map(|&p| JointDef::new("", p, Transform::IDENTITY))
            .collect();
        let (_, remap) = Skeleton::new(defs).unwrap();
        let expect: Vec<u16> = order.iter().map(|&j| j as u16).collect();
        proptest::prop_assert_eq!(remap.new_to_old, expect);
    }
}
