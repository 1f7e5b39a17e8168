//! The guide's UDP wire format (`proguide::guide::protocol`): any bytes
//! decode or give an error code without panicking; valid encodings round-trip.

use proguide::guide::protocol::{
    decode, decode_request, encode, encode_env, encode_error, encode_pose, EnvAckMsg, ErrorCode,
    Message, PoseMsg, ReplyMsg, ENV_ACK_LEN, MAGIC, POSE_LEN, REPLY_LEN,
};
use proptest::prelude::*;

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6..1e6f64,
        any::<f64>().prop_filter("finite", |x| x.is_finite())
    ]
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (
            any::<u64>(),
            [finite(), finite(), finite()],
            [finite(), finite(), finite(), finite()]
        )
            .prop_map(|(seq, position, orientation)| Message::Pose(PoseMsg {
                seq,
                position,
                orientation
            })),
        (any::<u64>(), prop::collection::vec(finite(), 0..40))
            .prop_map(|(seq, env)| Message::Env { seq, env }),
        (
            any::<u64>(),
            [finite(), finite(), finite()],
            [finite(), finite(), finite()],
            finite(),
            finite()
        )
            .prop_map(
                |(seq, force, torque, phase, stiffness)| Message::Reply(ReplyMsg {
                    seq,
                    force,
                    torque,
                    phase,
                    stiffness
                })
            ),
        (any::<u64>(), any::<u32>(), "\\PC{0,60}")
            .prop_map(|(seq, code, message)| Message::Error { seq, code, message }),
        (any::<u64>(), any::<u64>(), finite()).prop_map(|(seq, generation, seconds)| {
            Message::EnvAck(EnvAckMsg {
                seq,
                generation,
                seconds,
            })
        }),
    ]
}

/// A valid header followed by arbitrary bytes: reaches the per-kind checks.
fn headed_bytes() -> impl Strategy<Value = Vec<u8>> {
    (0u32..8, prop::collection::vec(any::<u8>(), 0..120)).prop_map(|(kind, rest)| {
        let mut b = MAGIC.to_le_bytes().to_vec();
        b.extend_from_slice(&kind.to_le_bytes());
        b.extend(rest);
        b
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn any_bytes_decode_or_give_a_code(b in prop::collection::vec(any::<u8>(), 0..200)) {
        // The server's parser: a request or an error code, never a panic.
        match decode_request(&b) {
            Ok(Message::Pose(_)) | Ok(Message::Env { .. }) => {}
            Ok(other) => prop_assert!(false, "not a request: {:?}", other),
            Err(e) => prop_assert!(ErrorCode::from_u32(e.code as u32).is_some()),
        }
        match decode(&b) {
            Ok(m @ Message::Error { .. }) => prop_assert_eq!(decode(&encode(&m)).unwrap(), m),
            Ok(m) => prop_assert_eq!(encode(&m), b),
            Err(e) => prop_assert!(ErrorCode::from_u32(e.code as u32).is_some()),
        }
    }

    #[test]
    fn headed_bytes_decode_or_give_a_code(b in headed_bytes()) {
        if let Ok(m) = decode_request(&b) {
            let is_request = matches!(m, Message::Pose(_) | Message::Env { .. });
            prop_assert!(is_request, "not a request: {:?}", m);
        }
        match decode(&b) {
            // Whatever decodes re-encodes to the same bytes (an error
            // message is read leniently: invalid UTF-8 becomes U+FFFD).
            Ok(m @ Message::Error { .. }) => prop_assert_eq!(decode(&encode(&m)).unwrap(), m),
            Ok(m) => prop_assert_eq!(encode(&m), b),
            Err(e) => {
                prop_assert!(ErrorCode::from_u32(e.code as u32).is_some());
                prop_assert!(!e.message.is_empty());
            }
        }
    }

    #[test]
    fn valid_encodings_round_trip(m in message()) {
        let b = encode(&m);
        let back = decode(&b).unwrap();
        prop_assert_eq!(back, m);
    }

    #[test]
    fn truncated_or_extended_datagrams_are_length_errors(m in message(), cut in 1usize..8, extra in 1usize..8) {
        let b = encode(&m);
        // One byte of an env vector or an error message changes its meaning
        // but stays decodable only if lengths still agree; they never do here.
        if b.len() > 16 + cut {
            let e = decode(&b[..b.len() - cut]).unwrap_err();
            prop_assert_eq!(e.code, ErrorCode::Length);
        }
        let mut longer = b.clone();
        longer.extend(std::iter::repeat_n(0u8, extra));
        if !matches!(m, Message::Env { .. }) || extra % 8 != 0 {
            let e = decode(&longer).unwrap_err();
            prop_assert_eq!(e.code, ErrorCode::Length);
        }
    }
}

#[test]
fn documented_layout_and_codes() {
    let p = PoseMsg {
        seq: 7,
        position: [1.0, 2.0, 3.0],
        orientation: [1.0, 0.0, 0.0, 0.0],
    };
    let b = encode_pose(&p);
    assert_eq!(b.len(), POSE_LEN);
    assert_eq!(&b[0..4], b"GPD1");
    assert_eq!(u32::from_le_bytes(b[4..8].try_into().unwrap()), 1);
    assert_eq!(u64::from_le_bytes(b[8..16].try_into().unwrap()), 7);
    assert_eq!(f64::from_le_bytes(b[16..24].try_into().unwrap()), 1.0);
    assert_eq!(f64::from_le_bytes(b[40..48].try_into().unwrap()), 1.0);
    assert_eq!(encode(&decode(&b).unwrap()), b.to_vec());
    let r = encode(&Message::Reply(ReplyMsg {
        seq: 1,
        force: [0.0; 3],
        torque: [0.0; 3],
        phase: 0.5,
        stiffness: 10.0,
    }));
    assert_eq!(r.len(), REPLY_LEN);
    assert_eq!(f64::from_le_bytes(r[64..72].try_into().unwrap()), 0.5);
    assert_eq!(f64::from_le_bytes(r[72..80].try_into().unwrap()), 10.0);
    let a = encode(&Message::EnvAck(EnvAckMsg {
        seq: 3,
        generation: 2,
        seconds: 0.01,
    }));
    assert_eq!(a.len(), ENV_ACK_LEN);
    let e = encode_env(9, &[1.0, 2.0]);
    assert_eq!(e.len(), 24 + 16);

    // Each rejection and its code.
    assert_eq!(decode(&[]).unwrap_err().code, ErrorCode::Short);
    assert_eq!(decode(&b[..7]).unwrap_err().code, ErrorCode::Short);
    let mut m = b;
    m[0] = b'X';
    assert_eq!(decode(&m).unwrap_err().code, ErrorCode::Magic);
    let mut k = b;
    k[4] = 9;
    let err = decode(&k).unwrap_err();
    assert_eq!(err.code, ErrorCode::Kind);
    assert_eq!(err.seq, 7);
    assert_eq!(decode(&b[..71]).unwrap_err().code, ErrorCode::Length);
    let mut long = b.to_vec();
    long.push(0);
    assert_eq!(decode(&long).unwrap_err().code, ErrorCode::Length);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut n = b;
        n[24..32].copy_from_slice(&bad.to_le_bytes());
        assert_eq!(decode(&n).unwrap_err().code, ErrorCode::NonFinite);
        let mut q = b;
        q[64..72].copy_from_slice(&bad.to_le_bytes());
        assert_eq!(decode(&q).unwrap_err().code, ErrorCode::NonFinite);
        let mut ev = encode_env(1, &[1.0, 2.0, 3.0]);
        ev[32..40].copy_from_slice(&bad.to_le_bytes());
        assert_eq!(decode(&ev).unwrap_err().code, ErrorCode::NonFinite);
    }
    let mut ev = encode_env(1, &[1.0, 2.0]);
    ev[16..20].copy_from_slice(&3u32.to_le_bytes());
    assert_eq!(decode(&ev).unwrap_err().code, ErrorCode::Length);
    let mut ev = encode_env(1, &[1.0, 2.0]);
    ev[20] = 1;
    assert_eq!(decode(&ev).unwrap_err().code, ErrorCode::Reserved);
    // Error messages are cut at a character boundary.
    let long_msg = "é".repeat(300);
    let b = encode_error(1, 4, &long_msg);
    match decode(&b).unwrap() {
        Message::Error { message, .. } => {
            assert!(message.len() <= 256 && message.chars().all(|c| c == 'é'))
        }
        other => panic!("{other:?}"),
    }
    for c in ErrorCode::ALL {
        assert_eq!(ErrorCode::from_u32(c as u32), Some(c));
        assert!(!c.name().is_empty());
    }
}
