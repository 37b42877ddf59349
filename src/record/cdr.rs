//! Messages as rosbag2 stores them: the 4-byte CDR encapsulation header, then the message in
//! plain CDR. Serialised with cdr-encoding, the crate ros2-client itself uses, so that a bag
//! holds exactly the bytes that go on the wire.

use crate::protocol::msgs::{Header, Time, TransitionMsg};
use anyhow::{Context, Result, bail};
use byteorder::{BigEndian, LittleEndian};
use serde::{Serialize, de::DeserializeOwned};

/// Encapsulation headers: plain CDR, little endian (what every ROS 2 rmw writes) and big endian.
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
const CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// The serialised message, little endian, header included.
pub fn encode<M: Serialize>(message: &M) -> Result<Vec<u8>> {
    let body = cdr_encoding::to_vec::<M, LittleEndian>(message).context("CDR serialisation")?;
    Ok([CDR_LE.as_slice(), &body].concat())
}

/// The message in `data`, which must be the whole of it: a payload of another type rarely
/// decodes to exactly its own length. Writers may pad the end to a multiple of 4, so up to
/// 3 zero bytes may follow.
pub fn decode<M: DeserializeOwned>(data: &[u8]) -> Result<M> {
    let Some((header, body)) = data.split_first_chunk::<4>() else {
        bail!("{} bytes: shorter than the CDR header", data.len())
    };
    // The options bytes (2 and 3) may carry the padding count; only the representation matters.
    let (message, used) = match [header[0], header[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<M, LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<M, BigEndian>(body),
        other => bail!(
            "encapsulation {other:02x?} is not plain CDR (expected {CDR_LE:02x?} or {CDR_BE:02x?})"
        ),
    }
    .context("CDR does not decode as this type")?;
    // Up to 3 bytes of padding may follow, of any value: Fast CDR (rmw_fastrtps, rclpy's
    // serialize_message) leaves what its buffer held there.
    let rest = &body[used.min(body.len())..];
    if rest.len() > 3 {
        bail!(
            "{} bytes left over after the message: not this type",
            rest.len()
        );
    }
    Ok(message)
}

/// A dac_msgs/Transition, as [`decode`] reads it, read straight from the bytes: the message
/// every rebuild reads by the million, for which going through serde field by field and value
/// by value was a third of the time. The fast path takes only what it can read in full (little
/// endian, NUL-terminated UTF-8 frame_id, bools 0 or 1); anything else, error or not, goes to
/// [`decode`], so the two accept exactly the same bytes (tested).
pub fn decode_transition(data: &[u8]) -> Result<TransitionMsg> {
    match data.split_first_chunk::<4>() {
        Some((&[0x00, 0x01, _, _], body)) => {
            read_transition(&mut Body { bytes: body, at: 0 }).map_or_else(|| decode(data), Ok)
        }
        _ => decode(data),
    }
}

fn read_transition(b: &mut Body) -> Option<TransitionMsg> {
    let header = Header {
        stamp: Time {
            sec: i32::from_le_bytes(b.take::<4>()?),
            nanosec: u32::from_le_bytes(b.take::<4>()?),
        },
        frame_id: b.string()?,
    };
    let t = TransitionMsg {
        header,
        env_id: u32::from_le_bytes(b.take::<4>()?),
        episode: u64::from_le_bytes(b.take::<8>()?),
        step: u32::from_le_bytes(b.take::<4>()?),
        observation: b.floats()?,
        action: b.floats()?,
        reward: f64::from_le_bytes(b.take::<8>()?),
        next_observation: b.floats()?,
        terminated: b.bool()?,
        truncated: b.bool()?,
    };
    // As in decode: up to 3 bytes of padding may follow.
    (b.bytes.len() - b.at <= 3).then_some(t)
}

/// A little-endian CDR body being read; CDR aligns each N-byte primitive to N bytes from the
/// body's start.
struct Body<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Body<'_> {
    fn next(&mut self, n: usize) -> Option<&[u8]> {
        let slice = self.bytes.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(slice)
    }

    /// An N-byte primitive, aligned.
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.next(self.at.next_multiple_of(N) - self.at)?;
        self.next(N)?.try_into().ok()
    }

    fn string(&mut self) -> Option<String> {
        let length = u32::from_le_bytes(self.take::<4>()?) as usize;
        let (&nul, text) = self.next(length)?.split_last()?;
        (nul == 0).then(|| std::str::from_utf8(text).ok().map(str::to_owned))?
    }

    fn floats(&mut self) -> Option<Vec<f32>> {
        let count = u32::from_le_bytes(self.take::<4>()?) as usize;
        let bytes = self.next(count.checked_mul(4)?)?;
        Some(
            bytes
                .chunks_exact(4)
                .map(|v| f32::from_le_bytes(v.try_into().expect("4 bytes")))
                .collect(),
        )
    }

    fn bool(&mut self) -> Option<bool> {
        match self.next(1)? {
            [0] => Some(false),
            [1] => Some(true),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::msgs::{Header, Reward, Time, TransitionMsg};

    #[test]
    fn padding_of_any_value_is_read_past_and_more_than_padding_is_refused() {
        use crate::protocol::msgs::Bool;
        // std_msgs/Bool as rclpy's serialize_message wrote it into a bag: Fast CDR pads the
        // body to 4 bytes with whatever its buffer held.
        let rclpy = [0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x55, 0x00];
        assert!(!decode::<Bool>(&rclpy).unwrap().data);
        assert!(
            decode::<Bool>(&[0x00, 0x01, 0x00, 0x00, 0x01])
                .unwrap()
                .data
        );
        let too_long = [0x00, 0x01, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00];
        assert!(decode::<Bool>(&too_long).is_err());
    }

    #[test]
    fn a_message_round_trips_with_the_little_endian_header() {
        let reward = Reward {
            header: Header {
                stamp: Time { sec: 3, nanosec: 7 },
                frame_id: "f".into(),
            },
            env_id: 2,
            episode: 9,
            step: 4,
            reward: -0.1,
        };
        let bytes = encode(&reward).unwrap();
        assert_eq!(bytes[..4], CDR_LE);
        assert_eq!(decode::<Reward>(&bytes).unwrap(), reward);
    }

    #[test]
    fn wrong_headers_other_types_and_cut_payloads_are_errors() {
        let bytes = encode(&Reward {
            reward: 1.5,
            ..Reward::default()
        })
        .unwrap();
        assert!(decode::<Reward>(&bytes[..2]).is_err());
        assert!(
            decode::<Reward>(&[&[0x00, 0x03, 0, 0][..], &bytes[4..]].concat())
                .unwrap_err()
                .to_string()
                .contains("not plain CDR")
        );
        assert!(decode::<Reward>(&bytes[..bytes.len() - 1]).is_err());
        assert!(
            decode::<TransitionMsg>(&bytes).is_err(),
            "a Reward is not a Transition"
        );
        let mut padded = bytes.clone();
        padded.extend([0, 0]);
        assert!(decode::<Reward>(&padded).is_ok());
        padded.extend([0, 0]);
        assert!(decode::<Reward>(&padded).is_err());
    }

    /// Transitions with every field set, odd sizes and awkward values, little endian.
    fn transitions() -> Vec<TransitionMsg> {
        let special = [
            0.0,
            -0.0,
            f32::MIN_POSITIVE / 2.0,
            f32::MAX,
            f32::NEG_INFINITY,
            f32::NAN,
            1.5,
        ];
        [(0, 0, ""), (1, 1, "base_link"), (17, 6, "é"), (4, 3, "xy")]
            .iter()
            .enumerate()
            .map(|(k, &(n, m, frame))| TransitionMsg {
                header: Header {
                    stamp: Time {
                        sec: -(k as i32),
                        nanosec: 999_999_999,
                    },
                    frame_id: frame.into(),
                },
                env_id: k as u32 * 7,
                episode: u64::MAX - k as u64,
                step: 3 + k as u32,
                observation: (0..n).map(|i| special[i % special.len()]).collect(),
                action: (0..m).map(|i| i as f32 - 1.0).collect(),
                reward: f64::MIN_POSITIVE * k as f64 - 2.5,
                next_observation: (0..n).map(|i| -special[(i + k) % special.len()]).collect(),
                terminated: k % 2 == 1,
                truncated: k >= 2,
            })
            .collect()
    }

    /// What a decoder made of `data`, as bytes (NaN compares equal to itself there).
    fn read_as(decoded: Result<TransitionMsg>) -> Option<Vec<u8>> {
        decoded.ok().map(|t| encode(&t).unwrap())
    }

    #[test]
    fn the_fast_transition_path_reads_what_serde_reads() {
        for t in transitions() {
            let bytes = encode(&t).unwrap();
            assert!(
                read_transition(&mut Body {
                    bytes: &bytes[4..],
                    at: 0
                })
                .is_some(),
                "the fast path takes {:?}",
                t.header.frame_id
            );
            assert_eq!(read_as(decode_transition(&bytes)), Some(bytes.clone()));
            let big = [
                CDR_BE.as_slice(),
                &cdr_encoding::to_vec::<_, BigEndian>(&t).unwrap(),
            ]
            .concat();
            assert_eq!(
                read_as(decode_transition(&big)),
                Some(bytes.clone()),
                "big endian goes the general way"
            );
        }
    }

    #[test]
    fn the_fast_transition_path_accepts_exactly_what_serde_accepts() {
        // Every cut, and every byte set to values that break lengths, bools, UTF-8 and padding.
        for t in transitions() {
            let bytes = encode(&t).unwrap();
            let mut variants: Vec<Vec<u8>> =
                (0..bytes.len()).map(|n| bytes[..n].to_vec()).collect();
            variants.extend([
                [bytes.as_slice(), &[0]].concat(),
                [bytes.as_slice(), &[0, 0, 0, 0]].concat(),
                [bytes.as_slice(), &[1]].concat(),
            ]);
            for at in 0..bytes.len() {
                for value in [0x00, 0x01, 0x02, 0x7f, 0x80, 0xff] {
                    let mut changed = bytes.clone();
                    changed[at] = value;
                    variants.push(changed);
                }
            }
            for v in &variants {
                assert_eq!(
                    read_as(decode_transition(v)),
                    read_as(decode::<TransitionMsg>(v)),
                    "{v:02x?}"
                );
            }
        }
    }
}
