//! Messages as rosbag2 stores them: the 4-byte CDR encapsulation header, then the message in
//! plain CDR. Serialised with cdr-encoding, the crate ros2-client itself uses, so that a bag
//! holds exactly the bytes that go on the wire.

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
    let Some((header, body)) = data.split_first_chunk::<4>() else { bail!("{} bytes: shorter than the CDR header", data.len()) };
    // The options bytes (2 and 3) may carry the padding count; only the representation matters.
    let (message, used) = match [header[0], header[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<M, LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<M, BigEndian>(body),
        other => bail!("encapsulation {other:02x?} is not plain CDR (expected {CDR_LE:02x?} or {CDR_BE:02x?})"),
    }
    .context("CDR does not decode as this type")?;
    let rest = &body[used.min(body.len())..];
    if rest.len() > 3 || rest.iter().any(|&b| b != 0) {
        bail!("{} bytes left over after the message: not this type", rest.len());
    }
    Ok(message)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{Header, Reward, Time, Transition};

    #[test]
    fn a_message_round_trips_with_the_little_endian_header() {
        let reward = Reward { header: Header { stamp: Time { sec: 3, nanosec: 7 }, frame_id: "f".into() }, env_id: 2, episode: 9, step: 4, reward: -0.1 };
        let bytes = encode(&reward).unwrap();
        assert_eq!(bytes[..4], CDR_LE);
        assert_eq!(decode::<Reward>(&bytes).unwrap(), reward);
    }

    #[test]
    fn wrong_headers_other_types_and_cut_payloads_are_errors() {
        let bytes = encode(&Reward { reward: 1.5, ..Reward::default() }).unwrap();
        assert!(decode::<Reward>(&bytes[..2]).is_err());
        assert!(decode::<Reward>(&[&[0x00, 0x03, 0, 0][..], &bytes[4..]].concat()).unwrap_err().to_string().contains("not plain CDR"));
        assert!(decode::<Reward>(&bytes[..bytes.len() - 1]).is_err());
        assert!(decode::<Transition>(&bytes).is_err(), "a Reward is not a Transition");
        let mut padded = bytes.clone();
        padded.extend([0, 0]);
        assert!(decode::<Reward>(&padded).is_ok());
        padded.extend([0, 0]);
        assert!(decode::<Reward>(&padded).is_err());
    }
}
