//! The four-room maze against its definition: walls at 48 <= x < 53 and 48 <= y < 53 with doors at
//! [15, 25) and [75, 85) along each, a 100 x 100 boundary, moves that stop where they first cross
//! a wall (no sliding), and the visited-cell count.

use dac::env::maze::{ROOMS, START, room, travel};
use dac::env::{CellVisits, make};

fn assert_at(got: [f64; 2], want: [f64; 2]) {
    assert!(
        (got[0] - want[0]).abs() < 1e-12 && (got[1] - want[1]).abs() < 1e-12,
        "at {got:?}, expected {want:?}"
    );
}

#[test]
fn doors_let_the_agent_through() {
    // Vertical wall, both doors.
    assert_at(travel([47.5, 20.0], [1.0, 0.0]), [48.5, 20.0]);
    assert_at(travel([52.5, 80.0], [1.0, 0.0]), [53.5, 80.0]);
    // Horizontal wall, both doors, both directions.
    assert_at(travel([20.0, 47.5], [0.0, 1.0]), [20.0, 48.5]);
    assert_at(travel([80.0, 53.5], [0.0, -1.0]), [80.0, 52.5]);
    // A door's lower edge belongs to the door.
    assert_at(travel([47.5, 15.0], [1.0, 0.0]), [48.5, 15.0]);
}

#[test]
fn walls_stop_a_move_where_it_crosses_them() {
    assert_at(travel([47.5, 30.0], [1.0, 0.0]), [48.0, 30.0]);
    assert_at(travel([53.6, 60.0], [-1.0, 0.0]), [53.0, 60.0]);
    assert_at(travel([30.0, 47.2], [0.0, 1.0]), [30.0, 48.0]);
    assert_at(travel([90.0, 53.9], [0.0, -1.0]), [90.0, 53.0]);
    // Just above the door's upper edge (y = 25) is wall.
    assert_at(travel([47.5, 25.001], [1.0, 0.0]), [48.0, 25.001]);
}

#[test]
fn a_blocked_move_does_not_slide_along_the_wall() {
    // Crossing x = 48 half way: y has moved half of dy, not all of it.
    assert_at(travel([47.5, 30.0], [1.0, 0.5]), [48.0, 30.25]);
    assert_at(travel([30.0, 47.5], [-0.4, 1.0]), [29.8, 48.0]);
}

#[test]
fn the_boundary_stops_a_move_at_the_crossing() {
    assert_at(travel(START, [-1.0, -0.25]), [0.0, 0.375]);
    assert_at(travel([99.5, 10.0], [1.0, 1.0]), [100.0, 10.5]);
    assert_at(travel([10.0, 99.8], [0.0, 1.0]), [10.0, 100.0]);
    // Into the corner of the plane.
    assert_at(travel(START, [-1.0, -1.0]), [0.0, 0.0]);
}

#[test]
fn wall_corners_block_and_door_edges_pass() {
    // Straight into the lower-left corner (48, 25) of the wall piece above the first door.
    assert_at(travel([47.5, 24.5], [1.0, 1.0]), [48.0, 25.0]);
    // Just under that corner the move stays in the door.
    assert_at(travel([47.5, 24.0], [1.0, 0.9]), [48.5, 24.9]);
    // Into the centre cross, where both walls meet.
    assert_at(travel([47.5, 47.5], [1.0, 1.0]), [48.0, 48.0]);
}

#[test]
fn an_agent_on_a_wall_face_can_leave_but_not_enter() {
    let on_face = travel([47.5, 30.0], [1.0, 0.0]);
    assert_at(travel(on_face, [1.0, 0.0]), on_face);
    assert_at(travel(on_face, [-1.0, 0.0]), [47.0, 30.0]);
    assert_at(travel(on_face, [0.0, 1.0]), [48.0, 31.0]);
}

#[test]
fn the_env_clips_actions_and_ignores_nan() {
    let mut env = make("FourRoomMaze-v0", 0).unwrap();
    assert_eq!(env.reset(None), vec![0.5, 0.5]);
    assert_eq!(env.step(&[5.0, 0.5]).unwrap().observation, vec![1.5, 1.0]);
    assert_eq!(
        env.step(&[f32::NAN, 1.0]).unwrap().observation,
        vec![1.5, 2.0]
    );
    let step = env.step(&[0.0, 0.0]).unwrap();
    assert_eq!(
        (step.reward, step.terminated, step.truncated),
        (0.0, false, false)
    );
    assert!(
        env.step(&[0.0]).is_err(),
        "a wrong-sized action is an error"
    );
}

#[test]
fn episodes_end_by_truncation_at_1000_steps() {
    let mut env = make("FourRoomMaze-v0", 0).unwrap();
    env.reset(None);
    let flags: Vec<bool> = (0..1000)
        .map(|_| env.step(&[1.0, 1.0]).unwrap().truncated)
        .collect();
    assert!(!flags[..999].iter().any(|&f| f) && flags[999]);
}

#[test]
fn cell_visits_count_distinct_unit_cells() {
    let mut visits = CellVisits::default();
    assert_eq!(visits.distinct_cells(), 0);
    visits.record(0.5, 0.5, 1);
    visits.record(0.99, 0.01, 2);
    assert_eq!(visits.distinct_cells(), 1, "same cell (0, 0)");
    visits.record(1.0, 0.5, 3);
    visits.record(0.5, 1.0, 4);
    assert_eq!(visits.distinct_cells(), 3, "(1, 0) and (0, 1) are new");
    visits.record(100.0, 100.0, 5);
    visits.record(99.5, 99.5, 6);
    assert_eq!(
        visits.distinct_cells(),
        4,
        "the far boundary belongs to cell (99, 99)"
    );
    assert_eq!(visits.counts()[0], 2);
    assert_eq!(visits.counts()[99 * 100 + 99], 2);
    assert_eq!(visits.counts().iter().sum::<u64>(), 6);

    // Another seed's visits add per cell, and cells either visited count once.
    let mut other = CellVisits::default();
    other.record(0.5, 0.5, 7);
    other.record(50.5, 10.5, 8);
    visits.add(&other);
    assert_eq!(visits.distinct_cells(), 5);
    assert_eq!(visits.counts()[0], 3);
    assert_eq!(visits.counts()[10 * 100 + 50], 1);
}

#[test]
fn an_agent_walking_right_along_y_half_reaches_the_wall_and_no_further() {
    let mut env = make("FourRoomMaze-v0", 0).unwrap();
    let mut visits = CellVisits::default();
    let start = env.reset(None);
    visits.record(start[0], start[1], 0);
    for step in 1..=100 {
        let obs = env.step(&[1.0, 0.0]).unwrap().observation;
        visits.record(obs[0], obs[1], step);
    }
    assert_eq!(env.snapshot().physics, vec![48.0, 0.5]);
    assert_eq!(visits.distinct_cells(), 49, "cells x = 0..=48 along y = 0");
    assert_eq!(
        visits.first_entries(),
        [Some(0), None, None, None],
        "on the wall's face it is still in the first room"
    );
}

#[test]
fn rooms_split_at_the_walls_faces_and_doorways_belong_to_none() {
    assert_eq!(room(0.5, 0.5), Some(0));
    assert_eq!(room(48.0, 48.0), Some(0), "the faces toward the start");
    assert_eq!(room(53.0, 0.5), Some(1));
    assert_eq!(room(0.5, 53.0), Some(2));
    assert_eq!(room(99.0, 99.0), Some(3));
    assert_eq!(ROOMS[3], "top-right");
    assert_eq!(
        room(50.0, 20.0),
        None,
        "inside the vertical wall's lower door"
    );
    assert_eq!(
        room(80.0, 50.0),
        None,
        "inside the horizontal wall's right door"
    );
}

#[test]
fn first_entries_keep_the_step_each_room_was_first_reached() {
    let mut env = make("FourRoomMaze-v0", 0).unwrap();
    let mut visits = CellVisits::default();
    let start = env.reset(None);
    visits.record(start[0], start[1], 0);
    // Up to the lower door of the vertical wall (y in [15, 25)), through it, then up past the
    // horizontal wall through its right door (x in [75, 85)).
    let mut step = 0;
    let mut walk = |visits: &mut CellVisits, action: [f32; 2], times: usize| {
        for _ in 0..times {
            let obs = env.step(&action).unwrap().observation;
            step += 1;
            visits.record(obs[0], obs[1], step);
        }
    };
    walk(&mut visits, [0.0, 1.0], 20); // to (0.5, 20.5)
    walk(&mut visits, [1.0, 0.0], 53); // x 53.5: through the door at step 20 + 53
    assert_eq!(visits.first_entries(), [Some(0), Some(73), None, None]);
    walk(&mut visits, [1.0, 0.0], 27); // x 80.5
    walk(&mut visits, [0.0, 1.0], 33); // y 53.5: through the door at step 100 + 33
    assert_eq!(visits.first_entries(), [Some(0), Some(73), None, Some(133)]);

    // Merging seeds keeps each room's earliest entry.
    let mut other = CellVisits::default();
    other.record(0.5, 60.0, 40);
    other.record(60.0, 60.0, 500);
    visits.add(&other);
    assert_eq!(
        visits.first_entries(),
        [Some(0), Some(73), Some(40), Some(133)]
    );
}
