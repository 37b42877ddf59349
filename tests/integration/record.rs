//! Bags written by the recorder and read back: bit-exact round trips, file splits, files cut off
//! as a crash leaves them, the raw-topic rebuild, and malformed input.

use dac::protocol::msgs::{self, Header, Observation, Reward, Time};
use dac::record::{self, Compression, Qos, Recorder, RecorderOptions, Topic, transition_message};
use dac::transition::Transition;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// `name` in a fresh temporary folder (not created itself), removed with the returned guard.
fn scratch(name: &str) -> (tempfile::TempDir, PathBuf) {
    let root = tempfile::tempdir().unwrap();
    let path = root.path().join(name);
    (root, path)
}

/// Transitions with values that only an exact round trip keeps: -0, subnormals, extremes,
/// rewards that are not floats, both flags in every combination, several envs.
fn transitions(n: usize) -> Vec<Transition> {
    (0..n)
        .map(|i| {
            let x = i as f32;
            Transition {
                env_id: (i % 3) as u32,
                episode: (i / 7) as u64 + u64::from(u32::MAX),
                step: (i % 7) as u32,
                observation: vec![
                    x * 0.1,
                    -0.0,
                    f32::MIN_POSITIVE / 3.0,
                    f32::MAX,
                    1.0 / (x + 3.0),
                ],
                action: vec![(x * 0.37).sin(), -1.0],
                reward: (i as f64 * 0.1).exp() - 1.0 / 3.0,
                next_observation: vec![x * 0.2, f32::EPSILON, -f32::MAX, 0.0, f32::MIN_POSITIVE],
                terminated: i % 5 == 4,
                truncated: i % 4 == 3,
            }
        })
        .collect()
}

fn header(i: usize) -> Header {
    Header {
        stamp: Time {
            sec: 1000 + i as i32,
            nanosec: 7,
        },
        frame_id: String::new(),
    }
}

/// Log time of the i-th message: 1 ms apart.
fn log_time(i: usize) -> u64 {
    1_700_000_000_000_000_000 + i as u64 * 1_000_000
}

fn record(dir: &Path, options: RecorderOptions, ts: &[Transition]) -> record::BagMetadata {
    let mut recorder = Recorder::create(dir, options).unwrap();
    let topic = recorder
        .add_topic::<msgs::TransitionMsg>("/dac/transitions", Qos::default())
        .unwrap();
    for (i, t) in ts.iter().enumerate() {
        recorder
            .write(topic, &transition_message(t, header(i)), log_time(i))
            .unwrap();
    }
    recorder.finish().unwrap()
}

/// A transition's fields, floats by their bits.
type Bits = (u32, u64, u32, Vec<u32>, Vec<u32>, u64, Vec<u32>, bool, bool);

fn bits(ts: &[Transition]) -> Vec<Bits> {
    let b = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    ts.iter()
        .map(|t| {
            (
                t.env_id,
                t.episode,
                t.step,
                b(&t.observation),
                b(&t.action),
                t.reward.to_bits(),
                b(&t.next_observation),
                t.terminated,
                t.truncated,
            )
        })
        .collect()
}

fn mcap_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort_by_key(|p| {
        p.file_stem()
            .unwrap()
            .to_string_lossy()
            .rsplit('_')
            .next()
            .unwrap()
            .parse::<u64>()
            .unwrap()
    });
    files
}

#[test]
fn transitions_read_back_bit_for_bit_with_every_compression() {
    let written = transitions(200);
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let (_dir_root, dir) = scratch(&format!("roundtrip-{compression:?}"));
        let metadata = record(
            &dir,
            RecorderOptions {
                compression,
                ..RecorderOptions::default()
            },
            &written,
        );
        assert_eq!(metadata.files.len(), 1);
        assert_eq!(
            (
                metadata.topics[0].message_count,
                metadata.files[0].message_count
            ),
            (200, 200)
        );
        let rebuilt = record::rebuild(std::slice::from_ref(&dir), false).unwrap();
        assert_eq!(
            bits(&rebuilt.transitions),
            bits(&written),
            "{compression:?}"
        );
        let s = &rebuilt.summary;
        assert_eq!(
            (s.transitions, s.drops.total(), s.truncated_files().count()),
            (200, 0, 0)
        );
        assert_eq!(s.time_range.0, Some((log_time(0), log_time(199))));
        // The same file, bare, reads the same.
        let bare = record::rebuild(
            &[dir.join(format!("roundtrip-{compression:?}_0.mcap"))],
            false,
        )
        .unwrap();
        assert_eq!(bits(&bare.transitions), bits(&written));
    }
}

#[test]
fn the_file_is_ros2_mcap_as_an_independent_mcap_reader_sees_it() {
    let (_dir_root, dir) = scratch("layout");
    let written = transitions(20);
    record(&dir, RecorderOptions::default(), &written);
    let bytes = std::fs::read(dir.join("layout_0.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished file has a summary");
    assert_eq!(summary.stats.as_ref().unwrap().message_count, 20);
    let messages: Vec<mcap::Message> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let channel = &messages[0].channel;
    assert_eq!(
        (channel.topic.as_str(), channel.message_encoding.as_str()),
        ("/dac/transitions", "cdr")
    );
    assert_eq!(
        channel.metadata["offered_qos_profiles"],
        Qos::default().to_rosbag2_yaml()
    );
    let schema = channel.schema.as_ref().unwrap();
    assert_eq!(
        (schema.name.as_str(), schema.encoding.as_str()),
        ("dac_msgs/msg/Transition", "ros2msg")
    );
    let text = String::from_utf8(schema.data.to_vec()).unwrap();
    assert!(text.starts_with(include_str!("../../msg/msg/Transition.msg")));
    assert!(
        text.contains(&format!("{}\nMSG: std_msgs/Header\n", "=".repeat(80)))
            && text.contains("MSG: builtin_interfaces/Time\n")
    );
    for (i, m) in messages.iter().enumerate() {
        assert_eq!(m.data[..4], [0, 1, 0, 0], "CDR little endian");
        assert_eq!(
            (m.log_time, m.publish_time),
            (log_time(i), (1000 + i as u64) * 1_000_000_000 + 7),
            "log time as given, publish time the stamp"
        );
        let decoded: msgs::TransitionMsg =
            cdr_encoding::from_bytes::<_, byteorder::LittleEndian>(&m.data[4..])
                .unwrap()
                .0;
        assert_eq!(decoded, transition_message(&written[i], header(i)));
    }
    // The profile is in the file's header record.
    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    assert!(matches!(header, mcap::records::Record::Header(h) if h.profile == "ros2"));
    let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(
        yaml.contains("storage_identifier: mcap")
            && yaml.contains("layout_0.mcap")
            && yaml.contains("dac_msgs/msg/Transition")
    );
}

#[test]
fn a_bag_split_by_size_keeps_every_message_across_its_files() {
    let (_dir_root, dir) = scratch("split-size");
    let written = transitions(300);
    let options = RecorderOptions {
        max_bag_size: Some(8 * 1024),
        flush_interval: Duration::ZERO,
        compression: Compression::None,
        ..RecorderOptions::default()
    };
    let metadata = record(&dir, options, &written);
    let files = mcap_files(&dir);
    assert!(files.len() >= 4, "{} files", files.len());
    assert_eq!(
        metadata
            .files
            .iter()
            .map(|f| f.path.clone())
            .collect::<Vec<_>>(),
        files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect::<Vec<_>>()
    );
    assert_eq!(
        metadata.files.iter().map(|f| f.message_count).sum::<u64>(),
        300
    );
    for (file, entry) in files.iter().zip(&metadata.files) {
        let bytes = std::fs::read(file).unwrap();
        let stats = mcap::Summary::read(&bytes).unwrap().unwrap().stats.unwrap();
        assert_eq!(
            stats.message_count, entry.message_count,
            "every file is finished"
        );
        // A file's messages end at the first one past the bound (its summary follows them).
        let data_end = mcap::read::footer(&bytes).unwrap().summary_start;
        assert!(
            data_end < 8 * 1024 + 1024,
            "{} holds {data_end} bytes of messages",
            file.display()
        );
    }
    let rebuilt = record::rebuild(&[dir], false).unwrap();
    assert_eq!(bits(&rebuilt.transitions), bits(&written));
    assert_eq!(rebuilt.summary.files.len(), files.len());
}

#[test]
fn a_bag_split_by_duration_starts_a_file_per_period() {
    let (_dir_root, dir) = scratch("split-duration");
    let written = transitions(100);
    // Messages 1 ms apart, files of 10 ms: 10 messages each.
    let metadata = record(
        &dir,
        RecorderOptions {
            max_bag_duration: Some(Duration::from_millis(10)),
            ..RecorderOptions::default()
        },
        &written,
    );
    assert_eq!(
        metadata
            .files
            .iter()
            .map(|f| f.message_count)
            .collect::<Vec<_>>(),
        vec![10; 10]
    );
    assert_eq!(
        metadata.files[3].time_range.0,
        Some((log_time(30), log_time(39)))
    );
    assert_eq!(
        bits(&record::rebuild(&[dir], false).unwrap().transitions),
        bits(&written)
    );
}

/// The end offset of every chunk of a finished file, from its own index.
fn chunk_ends(file: &Path) -> Vec<u64> {
    let bytes = std::fs::read(file).unwrap();
    mcap::Summary::read(&bytes)
        .unwrap()
        .unwrap()
        .chunk_indexes
        .iter()
        .map(|c| c.chunk_start_offset + c.chunk_length)
        .collect()
}

#[test]
fn a_file_cut_anywhere_yields_exactly_the_transitions_of_its_complete_chunks() {
    let written = transitions(40);
    for compression in [Compression::Zstd, Compression::None] {
        let (_dir_root, dir) = scratch(&format!("cut-{compression:?}"));
        // A zero flush interval closes a chunk after every message: one message per chunk.
        record(
            &dir,
            RecorderOptions {
                flush_interval: Duration::ZERO,
                compression,
                ..RecorderOptions::default()
            },
            &written,
        );
        let file = dir.join(format!("cut-{compression:?}_0.mcap"));
        let ends = chunk_ends(&file);
        assert_eq!(ends.len(), 40);
        let bytes = std::fs::read(&file).unwrap();
        let (_cut_dir_root, cut_dir) = scratch(&format!("cut-{compression:?}-copy"));
        std::fs::create_dir_all(&cut_dir).unwrap();
        let cut_file = cut_dir.join("cut.mcap");
        // Every offset over the first chunks, around the last one and at the end, a stride
        // elsewhere (the summary included).
        let last = *ends.last().unwrap() as usize;
        let offsets = (0..(ends[2] as usize + 5))
            .chain((0..bytes.len()).step_by(29))
            .chain(last - 2..last + 40)
            .chain(bytes.len() - 3..=bytes.len());
        for cut in offsets {
            std::fs::write(&cut_file, &bytes[..cut]).unwrap();
            let rebuilt = record::rebuild(std::slice::from_ref(&cut_file), false)
                .unwrap_or_else(|e| panic!("cut at {cut}: {e:#}"));
            let complete = ends.iter().filter(|&&end| end <= cut as u64).count();
            assert_eq!(
                bits(&rebuilt.transitions),
                bits(&written[..complete]),
                "{compression:?} cut at {cut} of {}",
                bytes.len()
            );
            match rebuilt.summary.files[0].truncation.clone() {
                Some(t) => assert_eq!(t.readable_bytes + t.unreadable_bytes, cut as u64),
                None => assert_eq!(
                    cut,
                    bytes.len(),
                    "a cut at {cut} is reported, even one in the summary"
                ),
            }
        }
    }
}

#[test]
fn a_recorder_killed_mid_file_leaves_what_it_flushed_and_metadata_for_its_finished_files() {
    let (_dir_root, dir) = scratch("crash");
    let written = transitions(60);
    let options = RecorderOptions {
        flush_interval: Duration::from_millis(100),
        max_bag_duration: Some(Duration::from_millis(20)),
        ..RecorderOptions::default()
    };
    let mut recorder = Recorder::create(&dir, options).unwrap();
    let topic: Topic<msgs::TransitionMsg> = recorder
        .add_topic("/dac/transitions", Qos::default())
        .unwrap();
    // 50 messages: files 0 and 1 finish (20 ms each); file 2 holds 10.
    for (i, t) in written[..50].iter().enumerate() {
        recorder
            .write(topic, &transition_message(t, header(i)), log_time(i))
            .unwrap();
    }
    std::thread::sleep(Duration::from_millis(120));
    recorder.tick().unwrap();
    // Written after the last flush, within the interval: lost in a crash.
    for (i, t) in written.iter().enumerate().skip(50) {
        recorder
            .write(topic, &transition_message(t, header(i)), log_time(i))
            .unwrap();
    }
    // The crash: the folder as it is on disk now, and the recorder never finishes.
    let (_copy_root, copy) = scratch("crash-copy");
    std::fs::create_dir_all(&copy).unwrap();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, copy.join(path.file_name().unwrap())).unwrap();
    }
    std::mem::forget(recorder);
    let listed = std::fs::read_to_string(copy.join("metadata.yaml")).unwrap();
    assert!(
        listed.contains("crash_0.mcap")
            && listed.contains("crash_1.mcap")
            && !listed.contains("crash_2.mcap"),
        "{listed}"
    );
    let rebuilt = record::rebuild(&[copy], false).unwrap();
    assert_eq!(bits(&rebuilt.transitions), bits(&written[..50]));
    let truncated: Vec<_> = rebuilt.summary.truncated_files().collect();
    assert_eq!(truncated.len(), 1);
    assert!(truncated[0].path.ends_with("crash_2.mcap"));
}

/// Raw messages of two envs as a sim would publish them, with the transitions they make.
fn raw_stream() -> (Vec<(u64, RawMessage)>, Vec<Transition>) {
    let mut messages = Vec::new();
    let mut expected = Vec::new();
    let mut time = 0;
    for env_id in [4, 9] {
        for episode in 0..3u64 {
            let length = 3 + episode as u32 + env_id;
            let data = |step: u32| vec![env_id as f32, episode as f32, step as f32 * 0.25];
            messages.push((
                time,
                RawMessage::O(Observation {
                    env_id,
                    episode,
                    step: 0,
                    data: data(0),
                    ..Observation::default()
                }),
            ));
            for step in 1..=length {
                time += 10;
                let ended = step == length;
                let action = vec![step as f32 / 10.0];
                let obs = Observation {
                    env_id,
                    episode,
                    step,
                    data: data(step),
                    applied_action: action.clone(),
                    terminated: ended && episode == 1,
                    truncated: ended && episode != 1,
                    ..Observation::default()
                };
                let reward = Reward {
                    env_id,
                    episode,
                    step,
                    reward: step as f64 * -0.5 + env_id as f64,
                    ..Reward::default()
                };
                expected.push(Transition {
                    env_id,
                    episode,
                    step: step - 1,
                    observation: data(step - 1),
                    action,
                    reward: reward.reward,
                    next_observation: data(step),
                    terminated: obs.terminated,
                    truncated: obs.truncated,
                });
                // Every other reward arrives before its observation.
                let reward_time = if step % 2 == 0 { time - 1 } else { time + 1 };
                messages.push((time, RawMessage::O(obs)));
                messages.push((reward_time, RawMessage::R(reward)));
            }
            time += 10;
        }
    }
    (messages, expected)
}

enum RawMessage {
    O(Observation),
    R(Reward),
}

#[test]
fn the_raw_topics_rebuild_into_the_transitions_they_make() {
    let (mut messages, expected) = raw_stream();
    // Files hold messages as the recorder received them; the reader orders by log time.
    messages.reverse();
    let (_dir_root, dir) = scratch("raw");
    let options = RecorderOptions {
        max_bag_size: Some(2048),
        flush_interval: Duration::ZERO,
        ..RecorderOptions::default()
    };
    let mut recorder = Recorder::create(&dir, options).unwrap();
    let observations = recorder
        .add_topic::<Observation>("/robot/observation", Qos::default())
        .unwrap();
    let rewards = recorder
        .add_topic::<Reward>("/robot/reward", Qos::default())
        .unwrap();
    for (time, message) in &messages {
        match message {
            RawMessage::O(o) => recorder.write(observations, o, *time).unwrap(),
            RawMessage::R(r) => recorder.write(rewards, r, *time).unwrap(),
        }
    }
    recorder.finish().unwrap();
    let rebuilt = record::rebuild(&[dir], true).unwrap();
    assert!(
        rebuilt.summary.files.len() > 2,
        "the messages are spread over files"
    );
    // The join hands transitions out as their last part arrives: in log-time order per env.
    let mut got = rebuilt.transitions.clone();
    got.sort_by_key(|t| (t.env_id, t.episode, t.step));
    assert_eq!(bits(&got), bits(&expected));
    assert_eq!(rebuilt.summary.drops.total(), 0);
    assert_eq!(rebuilt.summary.episodes, 6);
}

#[test]
fn a_played_bag_gives_the_same_transitions_from_either_source() {
    let (_dir_root, dir) = scratch("play");
    let episodes = dac::play::play("FourRoomMaze-v0", 3, 5, Some(&dir), |_, _| {}).unwrap();
    let from_transitions = record::rebuild(std::slice::from_ref(&dir), false).unwrap();
    let from_topics = record::rebuild(&[dir], true).unwrap();
    assert_eq!(
        bits(&from_transitions.transitions),
        bits(&from_topics.transitions)
    );
    assert_eq!(
        from_transitions.summary.transitions,
        episodes.iter().map(|e| u64::from(e.steps)).sum::<u64>()
    );
    let returns: Vec<f64> = episodes.iter().map(|e| e.episode_return).collect();
    assert_eq!(from_topics.summary.episode_returns[&0], returns);
    assert_eq!(
        (
            from_topics.summary.drops.total(),
            from_transitions.summary.drops.total()
        ),
        (0, 0)
    );
}

/// A one-channel MCAP file written by the mcap crate alone, with any schema name and payloads.
fn foreign_file(path: &Path, schema_name: &str, payloads: &[Vec<u8>]) {
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(
            std::fs::File::create(path).unwrap(),
        ))
        .unwrap();
    let schema = writer.add_schema(schema_name, "ros2msg", b"").unwrap();
    let channel = writer
        .add_channel(schema, "/x/transitions", "cdr", &Default::default())
        .unwrap();
    for (i, data) in payloads.iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: i as u64,
            publish_time: 0,
        };
        writer.write_to_known_channel(&header, data).unwrap();
    }
    writer.finish().unwrap();
}

#[test]
fn malformed_input_is_an_error_or_a_counted_drop() {
    let (_dir_root, dir) = scratch("malformed");
    std::fs::create_dir_all(&dir).unwrap();
    let err = |paths: &[PathBuf]| format!("{:#}", record::rebuild(paths, false).unwrap_err());
    assert!(err(&[dir.join("missing")]).contains("does not exist"));
    assert!(err(std::slice::from_ref(&dir)).contains("holds no .mcap file"));
    std::fs::write(dir.join("notes.txt"), "not a bag at all").unwrap();
    assert!(err(&[dir.join("notes.txt")]).contains("not an MCAP file"));
    assert!(
        format!("{:#}", record::info(&[dir.join("notes.txt")]).unwrap_err())
            .contains("not an MCAP file")
    );
    assert!(format!("{:#}", record::rebuild(&[], false).unwrap_err()).contains("no bag given"));

    // A Transition channel whose messages are other things: counted, the good one kept.
    let good = transition_message(&transitions(1)[0], header(0));
    let payloads = vec![
        dac_cdr(&Reward {
            reward: 2.0,
            ..Reward::default()
        }),
        vec![0, 1, 0],
        [&[0x00, 0x07, 0, 0][..], &dac_cdr(&good)[4..]].concat(),
        dac_cdr(&good),
        dac_cdr(&msgs::TransitionMsg {
            observation: vec![1.0],
            ..good.clone()
        }),
        dac_cdr(&msgs::TransitionMsg {
            reward: f64::INFINITY,
            ..good.clone()
        }),
    ];
    let file = dir.join("foreign.mcap");
    foreign_file(&file, "dac_msgs/msg/Transition", &payloads);
    let rebuilt = record::rebuild(std::slice::from_ref(&file), false).unwrap();
    assert_eq!(bits(&rebuilt.transitions), bits(&transitions(1)));
    assert_eq!(
        (
            rebuilt.summary.drops.malformed,
            rebuilt.summary.drops.wrong_size,
            rebuilt.summary.drops.not_finite
        ),
        (3, 1, 1)
    );

    // Another type under the transitions' name is not read as transitions.
    foreign_file(&file, "other_msgs/msg/Transition", &[dac_cdr(&good)]);
    assert_eq!(
        record::rebuild(std::slice::from_ref(&file), false)
            .unwrap()
            .summary
            .transitions,
        0
    );

    // A damaged chunk stops the reading there, with the reason.
    let (_bag_root, bag) = scratch("damaged");
    record(
        &bag,
        RecorderOptions {
            flush_interval: Duration::ZERO,
            compression: Compression::None,
            ..RecorderOptions::default()
        },
        &transitions(10),
    );
    let path = bag.join("damaged_0.mcap");
    let ends = chunk_ends(&path);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[ends[5] as usize - 3] ^= 0xff;
    std::fs::write(&path, &bytes).unwrap();
    let rebuilt = record::rebuild(&[bag], false).unwrap();
    assert_eq!(bits(&rebuilt.transitions), bits(&transitions(5)));
    let truncation = rebuilt.summary.files[0].truncation.clone().unwrap();
    assert!(
        truncation.reason.to_lowercase().contains("crc"),
        "{}",
        truncation.reason
    );
    assert_eq!(
        rebuilt.summary.files[0].unreadable_messages,
        Some(5),
        "metadata.yaml tells what the file held"
    );
}

fn dac_cdr<M: serde::Serialize>(message: &M) -> Vec<u8> {
    [
        &[0u8, 1, 0, 0][..],
        &cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message).unwrap(),
    ]
    .concat()
}

#[test]
fn a_recorder_refuses_a_folder_in_use_and_a_topic_twice() {
    let (_dir_root, dir) = scratch("in-use");
    let mut recorder = Recorder::create(&dir, RecorderOptions::default()).unwrap();
    recorder.add_topic::<Reward>("/r", Qos::default()).unwrap();
    assert!(recorder.add_topic::<Reward>("/r", Qos::default()).is_err());
    let Err(error) = Recorder::create(&dir, RecorderOptions::default()) else {
        panic!("a second recorder in the same folder")
    };
    assert!(error.to_string().contains("not empty"));
    recorder.finish().unwrap();
    let info = record::info(&[dir]).unwrap();
    assert_eq!((info.messages, info.truncated), (0, false));
}

#[test]
fn the_sample_bag_reads_the_same_from_either_source() {
    let bag = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bags/pendulum_random");
    let from_transitions = record::rebuild(std::slice::from_ref(&bag), false).unwrap();
    let from_topics = record::rebuild(std::slice::from_ref(&bag), true).unwrap();
    assert_eq!(
        bits(&from_transitions.transitions),
        bits(&from_topics.transitions)
    );
    let s = &from_transitions.summary;
    assert_eq!(
        (
            s.transitions,
            s.episodes,
            s.drops.total(),
            s.truncated_files().count()
        ),
        (22, 5, 0, 0)
    );
    assert_eq!(s.episode_returns[&0], vec![2.0, 4.0, 2.0, 4.0, 5.0]);
    let info = record::info(&[bag]).unwrap();
    assert_eq!(
        info.topics
            .iter()
            .map(|t| (t.name.as_str(), t.messages))
            .collect::<Vec<_>>(),
        [
            ("/dac/env_info", 1),
            ("/dac/observation", 27),
            ("/dac/action", 22),
            ("/dac/reward", 22),
            ("/dac/transitions", 22)
        ]
    );
}

#[test]
fn every_sample_bag_holds_the_schemas_of_msg() {
    let bags = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bags");
    let mut samples: Vec<PathBuf> = std::fs::read_dir(&bags)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.join("metadata.yaml").is_file())
        .collect();
    samples.sort();
    assert_eq!(samples.len(), 2, "{samples:?}");
    for sample in samples {
        let info = record::info(std::slice::from_ref(&sample)).unwrap();
        assert!(
            info.stale_schemas.is_empty(),
            "{} holds schemas msg/ no longer has: {:?} (remake it with bags/make_samples.sh)",
            sample.display(),
            info.stale_schemas
        );
    }
}

#[test]
fn a_bag_an_older_build_wrote_still_rebuilds_and_its_stale_schema_is_named() {
    // bags/learner_pendulum as of 2026-12-13: its LearnerStats schema lacks the fields added
    // since (updates_discarded, transitions_removed, learning_halted, the command latencies).
    let old =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/learner_pendulum_2026_12_13");
    let info = record::info(std::slice::from_ref(&old)).unwrap();
    assert_eq!(info.stale_schemas, ["dac_msgs/msg/LearnerStats"]);
    let recorded = record::rebuild(std::slice::from_ref(&old), false).unwrap();
    let joined = record::rebuild(std::slice::from_ref(&old), true).unwrap();
    assert_eq!(recorded.summary.transitions, 300);
    assert_eq!(recorded.summary.drops.total(), 0);
    assert_eq!(bits(&recorded.transitions), bits(&joined.transitions));
    let out = std::process::Command::new(crate::common::BIN)
        .args(["bag", "info", old.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success()
            && stderr.contains("dac_msgs/msg/LearnerStats is not this build's (msg/)"),
        "{stderr}"
    );
}

#[test]
fn the_commands_read_a_cut_bag_and_refuse_what_is_not_one() {
    let dac = |args: &[&str]| {
        std::process::Command::new(crate::common::BIN)
            .args(args)
            .output()
            .unwrap()
    };
    let (_cut_root, cut) = scratch("cli-cut");
    std::fs::create_dir_all(&cut).unwrap();
    let sample = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bags/pendulum_random");
    std::fs::copy(sample.join("metadata.yaml"), cut.join("metadata.yaml")).unwrap();
    let bytes = std::fs::read(sample.join("pendulum_random_0.mcap")).unwrap();
    // Inside the one chunk the play's messages filled: nothing is left to read.
    std::fs::write(cut.join("pendulum_random_0.mcap"), &bytes[..200]).unwrap();
    let cut = cut.to_str().unwrap();

    let out = dac(&["bag", "rebuild", cut]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success()
            && text.starts_with("0 transitions")
            && text.contains("TRUNCATED after"),
        "{text}"
    );
    let info = dac(&["bag", "info", cut, "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["truncated"], true);
    assert_eq!(
        info["files"][0]["unreadable_messages"], 94,
        "metadata.yaml tells how many were lost"
    );

    for (args, message) in [
        (vec!["bag", "rebuild", "/nonexistent/bag"], "does not exist"),
        (
            vec!["bag", "rebuild", env!("CARGO_MANIFEST_DIR")],
            "holds no .mcap file",
        ),
        (
            vec![
                "bag",
                "info",
                concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"),
            ],
            "not an MCAP file",
        ),
    ] {
        let out = dac(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && stderr.contains(message) && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    }
}

/// A bag whose transitions carry their indices in the run (as the learner records them),
/// `ts[i]` being the run's `indices[i]`-th.
fn record_indexed(dir: &Path, ts: &[Transition], indices: impl Iterator<Item = u64>) {
    let mut recorder = Recorder::create(dir, RecorderOptions::default()).unwrap();
    let topic = recorder
        .add_indexed_topic::<msgs::TransitionMsg>("/dac/transitions", Qos::default())
        .unwrap();
    for ((i, t), index) in ts.iter().enumerate().zip(indices) {
        recorder
            .write_indexed(topic, &transition_message(t, header(i)), log_time(i), index)
            .unwrap();
    }
    recorder.finish().unwrap();
}

#[test]
fn transitions_carry_their_run_index_as_the_mcap_sequence_past_u32() {
    let (_dir_root, dir) = scratch("indexed");
    let ts = transitions(12);
    let first = u64::from(u32::MAX) - 5;
    record_indexed(&dir, &ts, first..);
    // The mcap crate reads it as MCAP says: the sequence, and what the channel says it is.
    let bytes = std::fs::read(dir.join("indexed_0.mcap")).unwrap();
    let messages: Vec<mcap::Message> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let sequences: Vec<u32> = messages.iter().map(|m| m.sequence).collect();
    let low: Vec<u32> = (first..first + 12).map(|i| i as u32).collect();
    assert_eq!(sequences, low);
    assert_eq!(
        messages[0]
            .channel
            .metadata
            .get("dac.sequence")
            .map(String::as_str),
        Some("index_in_run")
    );
    // The rebuild unwraps the low 32 bits into the run's indices.
    let rebuilt = record::rebuild(std::slice::from_ref(&dir), false).unwrap();
    assert_eq!(rebuilt.run_indices, Some((first..first + 12).collect()));
    // Unindexed bags (written before transitions carried their index) have none.
    let (_old_root, old) = scratch("unindexed");
    record(&old, RecorderOptions::default(), &ts);
    assert_eq!(record::rebuild(&[old], false).unwrap().run_indices, None);
}

/// A crash lost the end of the first bag (transitions 900-999) after the checkpoint took them
/// in (at 1000); the resumed run recorded 1000-1599 into a second bag and checkpointed at
/// 1500. A resume now must store 1500-1599 again: by index it does; by count (1500 of the 1500
/// the bags hold) it would store none.
#[test]
fn a_resume_lines_bags_up_with_the_checkpoint_by_run_index() {
    let ts = transitions(1600);
    let ((_first_root, first), (_second_root, second)) =
        (scratch("resume_000"), scratch("resume_001"));
    record_indexed(&first, &ts[..900], 0..);
    record_indexed(&second, &ts[1000..], 1000..);
    let bags = [first.clone(), second.clone()];
    let after = record::rebuild(&bags, false).unwrap().after(1500);
    assert_eq!(bits(&after), bits(&ts[1500..]));
    // Bags without indices are lined up by count, as before.
    let ((_old_first_root, old_first), (_old_second_root, old_second)) =
        (scratch("old_000"), scratch("old_001"));
    record(&old_first, RecorderOptions::default(), &ts[..900]);
    record(&old_second, RecorderOptions::default(), &ts[1000..]);
    let by_count = record::rebuild(&[old_first, old_second], false)
        .unwrap()
        .after(1200);
    assert_eq!(bits(&by_count), bits(&ts[1300..]));
}

/// A robot stack's message, for [`a_robot_stacks_bag_rebuilds_by_the_pairing_rule`].
enum StackMessage {
    /// Joint positions and velocities of `names` (values a, b), stamped at `stamp_ms`.
    State(&'static [&'static str], f64, u32),
    Reward(f64),
    Done,
    Command(Vec<f64>),
}

/// The robot of that test: joints `a` and `b`, positions then velocities, one effort command
/// in [-2, 2], watchdog 0.5 s, the newest step held a tick (real-time pacing).
fn stack_log() -> record::RobotLog {
    record::RobotLog {
        observation: record::RobotObservation::Joints {
            topic: "/joint_states".into(),
            joints: vec!["a".into(), "b".into()],
            fields: dac::protocol::robot_state::JointFields::PositionsVelocities,
        },
        reward_topic: "/reward".into(),
        done_topic: "/done".into(),
        command_topic: "/effort_controller/commands".into(),
        action_topic: "/robot_action".into(),
        action_low: vec![-2.0],
        action_high: vec![2.0],
        max_episode_steps: 0,
        watchdog_timeout_ns: 500_000_000,
        at_once: false,
    }
}

/// The observation a `State` with value `v` makes: positions v, v + 1; velocities -v, 2v.
fn joint_obs(v: f64) -> Vec<f32> {
    [v, v + 1.0, -v, 2.0 * v].map(|x| x as f32).to_vec()
}

#[test]
fn a_robot_stacks_bag_rebuilds_by_the_pairing_rule() {
    use StackMessage::{Command, Done, Reward, State};
    const AB: &[&str] = &["b", "a"];
    // (log time in ms, message), as a controller and a task node beside a robot would log
    // them; the comments say what the rule makes of each.
    let log: Vec<(u64, StackMessage)> = vec![
        (0, State(AB, 0.0, 1000)),
        (5, Command(vec![1.0])), // takes state 0, acts 0.5
        (10, Reward(1.0)),
        (20, State(AB, 1.0, 1020)), // stale: a newer one comes before the next command
        (21, State(AB, 2.0, 1040)),
        (22, Reward(0.5)),        // before the command taking state 2: in its step
        (25, Command(vec![0.0])), // step A: 0 -> 2, reward 1.5
        (30, Command(vec![0.0])), // an idle tick: no new state
        (40, Reward(2.0)),
        (41, State(AB, 2.0, 1040)), // state 2 again: a duplicate
        (45, Command(vec![0.0])),
        (50, State(&["a", "c"], 9.0, 1050)), // joint b missing: wrong size
        (55, Command(vec![0.0])),
        (57, Reward(f64::NAN)), // not finite: dropped
        (60, State(AB, 5.0, 1100)),
        (65, Command(vec![-2.0])), // step B: 2 -> 5, reward 2, acts -1
        (70, Reward(1.0)),
        (71, Done),
        (80, State(AB, 6.0, 1140)),
        (85, Command(vec![0.0])), // step C: 5 -> 6 terminated; the safe command
        (90, Reward(5.0)),        // between episodes: no step's
        (100, State(AB, 7.0, 1200)),
        (105, Command(vec![3.0])), // the reset state; beyond the bound: acts 1
        (110, Reward(1.0)),
        (120, State(AB, 8.0, 1220)),
        (125, Command(vec![1.0])), // step D: 7 -> 8
        (900, State(AB, 9.0, 2000)),
        (905, Command(vec![0.0])), // 780 ms since: D cut (truncated), 9 starts episode 2
        (910, Reward(1.0)),
        (920, State(AB, 10.0, 2020)),
        (925, Command(vec![0.0])), // step E: 9 -> 10
        (930, Reward(1.0)),
        (940, State(AB, 11.0, 2040)),
        (945, Command(vec![1.0, 1.0])), // step F: 10 -> 11; wrong length, so no action
        (950, Reward(1.0)),
        (960, State(AB, 12.0, 2060)),
        (965, Command(vec![0.0])), // no step (11 was not acted on); acts 0
        (970, Reward(0.25)),
        (980, State(AB, 13.0, 2080)),
        (985, Command(vec![0.0])), // step G: 12 -> 13, cut at the end of the log
    ];
    let step = |episode, step, from, action: f32, reward, to, terminated, truncated| Transition {
        env_id: 0,
        episode,
        step,
        observation: joint_obs(from),
        action: vec![action],
        reward,
        next_observation: joint_obs(to),
        terminated,
        truncated,
    };
    let expected = vec![
        step(0, 0, 0.0, 0.5, 1.5, 2.0, false, false),
        step(0, 1, 2.0, 0.0, 2.0, 5.0, false, false),
        step(0, 2, 5.0, -1.0, 1.0, 6.0, true, false),
        step(1, 0, 7.0, 1.0, 1.0, 8.0, false, true),
        step(2, 0, 9.0, 0.0, 1.0, 10.0, false, false),
        step(2, 1, 10.0, 0.0, 1.0, 11.0, false, false),
        step(2, 2, 12.0, 0.0, 0.25, 13.0, false, true),
    ];

    let (_dir_root, dir) = scratch("stack");
    let mut recorder = Recorder::create(&dir, RecorderOptions::default()).unwrap();
    let states = recorder
        .add_topic::<msgs::JointState>("/joint_states", Qos::default())
        .unwrap();
    let rewards = recorder
        .add_topic::<msgs::Float64>("/reward", Qos::default())
        .unwrap();
    let dones = recorder
        .add_topic::<msgs::Bool>("/done", Qos::default())
        .unwrap();
    let commands = recorder
        .add_topic::<msgs::Float64MultiArray>("/effort_controller/commands", Qos::default())
        .unwrap();
    for (ms, message) in &log {
        let time = log_time(0) + ms * 1_000_000;
        match message {
            State(names, v, stamp_ms) => {
                // Listed in the message's order: b before a.
                let by_name = |values: [f64; 2]| {
                    names
                        .iter()
                        .map(|n| if *n == "a" { values[0] } else { values[1] })
                        .collect()
                };
                let state = msgs::JointState {
                    header: Header {
                        stamp: Time {
                            sec: (stamp_ms / 1000) as i32,
                            nanosec: stamp_ms % 1000 * 1_000_000,
                        },
                        frame_id: String::new(),
                    },
                    name: names.iter().map(|n| n.to_string()).collect(),
                    position: by_name([*v, v + 1.0]),
                    velocity: by_name([-v, 2.0 * v]),
                    effort: Vec::new(),
                };
                recorder.write(states, &state, time).unwrap()
            }
            Reward(r) => recorder
                .write(rewards, &msgs::Float64 { data: *r }, time)
                .unwrap(),
            Done => recorder
                .write(dones, &msgs::Bool { data: true }, time)
                .unwrap(),
            Command(c) => {
                let command = msgs::Float64MultiArray {
                    data: c.clone(),
                    ..msgs::Float64MultiArray::default()
                };
                recorder.write(commands, &command, time).unwrap()
            }
        }
    }
    recorder.finish().unwrap();

    let rebuilt = record::rebuild_robot(std::slice::from_ref(&dir), &stack_log()).unwrap();
    assert_eq!(bits(&rebuilt.transitions), bits(&expected));
    let drops = &rebuilt.summary.drops;
    assert_eq!(
        (
            drops.stale,
            drops.duplicate,
            drops.wrong_size,
            drops.not_finite
        ),
        (1, 1, 2, 1),
        "{drops:?}"
    );
    let returns: Vec<f64> = rebuilt.summary.episode_returns[&0].clone();
    assert_eq!(
        returns,
        [4.5, 1.0, 2.25],
        "every episode starts and ends in the bag"
    );

    // A bag without the robot's topics says which is missing.
    let mut no_commands = stack_log();
    no_commands.command_topic = "/other_controller/commands".into();
    let error = record::rebuild_robot(std::slice::from_ref(&dir), &no_commands).unwrap_err();
    assert!(
        format!("{error:#}").contains("/other_controller/commands"),
        "{error:#}"
    );
    let mut other_states = stack_log();
    other_states.observation = record::RobotObservation::Array {
        topic: "/observation_array".into(),
        size: 4,
    };
    let error = record::rebuild_robot(&[dir], &other_states).unwrap_err();
    assert!(
        format!("{error:#}").contains("/observation_array"),
        "{error:#}"
    );
}
