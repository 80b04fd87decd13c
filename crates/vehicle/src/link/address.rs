//! MAVLink address strings, as MAVProxy and pymavlink spell them.
//!
//! `udpin:HOST:PORT` listens (`udp:` is the same, as in pymavlink), `udpout:HOST:PORT` sends to a
//! listener, `tcpin:HOST:PORT` accepts one client, `tcp:HOST:PORT` connects to a server (rust-mavlink
//! spells it `tcpout:`, also accepted), `serial:DEVICE:BAUD` opens a serial port.

use super::LinkError;

/// A parsed address. Host names are resolved when the link opens, not here.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkAddress {
    UdpIn { host: String, port: u16 },
    UdpOut { host: String, port: u16 },
    TcpIn { host: String, port: u16 },
    TcpOut { host: String, port: u16 },
    Serial { device: String, baud: u32 },
}

const FORMS: &str =
    "udpin:HOST:PORT, udp:HOST:PORT, udpout:HOST:PORT, tcpin:HOST:PORT, tcp:HOST:PORT or serial:DEVICE:BAUD";

impl LinkAddress {
    pub fn parse(text: &str) -> Result<Self, LinkError> {
        let bad = |reason: String| LinkError::BadAddress { address: text.to_string(), reason };
        let (scheme, rest) =
            text.split_once(':').ok_or_else(|| bad(format!("expected SCHEME:..., one of {FORMS}")))?;
        let host_port = |form: &str| -> Result<(String, u16), LinkError> {
            let (host, port) =
                rest.rsplit_once(':').ok_or_else(|| bad(format!("expected {form}:HOST:PORT")))?;
            // `[::1]` is how an IPv6 host is written beside a port.
            let bare = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')).unwrap_or(host);
            if bare.is_empty() || bare.contains(char::is_whitespace) {
                return Err(bad(format!("expected {form}:HOST:PORT with a host, got {host:?}")));
            }
            let port: u16 = port.parse().map_err(|_| {
                bad(format!("expected {form}:HOST:PORT with a port in 0..=65535, got {port:?}"))
            })?;
            Ok((host.to_string(), port))
        };
        match scheme.to_ascii_lowercase().as_str() {
            "udpin" | "udp" => host_port(scheme).map(|(host, port)| LinkAddress::UdpIn { host, port }),
            "udpout" => host_port(scheme).map(|(host, port)| LinkAddress::UdpOut { host, port }),
            "tcpin" => host_port(scheme).map(|(host, port)| LinkAddress::TcpIn { host, port }),
            "tcp" | "tcpout" => host_port(scheme).map(|(host, port)| LinkAddress::TcpOut { host, port }),
            "serial" => {
                let (device, baud) =
                    rest.rsplit_once(':').ok_or_else(|| bad("expected serial:DEVICE:BAUD".to_string()))?;
                if device.is_empty() {
                    return Err(bad("expected serial:DEVICE:BAUD with a device, e.g. /dev/ttyACM0".into()));
                }
                match baud.parse::<u32>() {
                    Ok(baud) if baud > 0 => Ok(LinkAddress::Serial { device: device.to_string(), baud }),
                    _ => Err(bad(format!("expected serial:DEVICE:BAUD with a baud rate > 0, got {baud:?}"))),
                }
            }
            other => Err(bad(format!("unknown scheme {other:?}; expected {FORMS}"))),
        }
    }
}

impl std::fmt::Display for LinkAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkAddress::UdpIn { host, port } => write!(f, "udpin:{host}:{port}"),
            LinkAddress::UdpOut { host, port } => write!(f, "udpout:{host}:{port}"),
            LinkAddress::TcpIn { host, port } => write!(f, "tcpin:{host}:{port}"),
            LinkAddress::TcpOut { host, port } => write!(f, "tcp:{host}:{port}"),
            LinkAddress::Serial { device, baud } => write!(f, "serial:{device}:{baud}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_pymavlink_forms_parse() {
        let p = |s: &str| LinkAddress::parse(s).unwrap();
        assert_eq!(p("udpin:0.0.0.0:14550"), LinkAddress::UdpIn { host: "0.0.0.0".into(), port: 14550 });
        assert_eq!(p("udp:0.0.0.0:14550"), p("udpin:0.0.0.0:14550"));
        assert_eq!(p("udpout:10.0.0.2:14555"), LinkAddress::UdpOut { host: "10.0.0.2".into(), port: 14555 });
        assert_eq!(p("tcpin:127.0.0.1:5760"), LinkAddress::TcpIn { host: "127.0.0.1".into(), port: 5760 });
        assert_eq!(p("tcp:localhost:5760"), LinkAddress::TcpOut { host: "localhost".into(), port: 5760 });
        assert_eq!(p("tcpout:localhost:5760"), p("tcp:localhost:5760"));
        assert_eq!(p("udpin:[::1]:14550"), LinkAddress::UdpIn { host: "[::1]".into(), port: 14550 });
        assert_eq!(
            p("serial:/dev/ttyACM0:921600"),
            LinkAddress::Serial { device: "/dev/ttyACM0".into(), baud: 921_600 }
        );
        assert_eq!(p("serial:COM3:57600").to_string(), "serial:COM3:57600");
        assert_eq!(p("UDP:1.2.3.4:5").to_string(), "udpin:1.2.3.4:5");
    }

    #[test]
    fn bad_strings_name_the_string_and_what_was_expected() {
        let msg = |s: &str| LinkAddress::parse(s).unwrap_err().to_string();
        for (text, expected) in [
            ("14550", "SCHEME"),
            ("udpin:14550", "udpin:HOST:PORT"),
            ("udpout:host:99999", "port in 0..=65535"),
            ("tcp::5760", "with a host"),
            ("serial:/dev/ttyACM0", "serial:DEVICE:BAUD"),
            ("serial:/dev/ttyACM0:fast", "baud rate"),
            ("serial::57600", "device"),
            ("mavlink:foo:1", "unknown scheme"),
        ] {
            let m = msg(text);
            assert!(m.contains(text) && m.contains(expected), "{text}: {m}");
        }
    }

    proptest! {
        #[test]
        fn no_string_panics(s in ".{0,40}") {
            let _ = LinkAddress::parse(&s);
        }

        #[test]
        fn no_scheme_like_string_panics(
            scheme in "(udp|udpin|udpout|tcp|tcpin|tcpout|serial|x)", body in "[:\\[\\]a-z0-9./ ]{0,20}",
        ) {
            if let Ok(a) = LinkAddress::parse(&format!("{scheme}:{body}")) {
                // What parses prints back to something that parses to the same address.
                prop_assert_eq!(LinkAddress::parse(&a.to_string()).unwrap(), a);
            }
        }
    }
}
