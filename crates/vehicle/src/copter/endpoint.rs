//! Where the simulated copter talks, in pymavlink's address syntax (as MAVProxy and ArduPilot SITL
//! take it), seen from the copter's side.

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr, ToSocketAddrs};

/// A refused address string: what was given and what was expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{address:?}: {reason}; expected udpin:HOST:PORT, udpout:HOST:PORT, tcpin:HOST:PORT or tcp:HOST:PORT"
)]
pub struct EndpointError {
    pub address: String,
    pub reason: String,
}

/// The copter's end of the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    /// `udpin:HOST:PORT` (or `udp:`): listen, and reply to whoever sent last, as ArduPilot SITL does.
    UdpIn(SocketAddr),
    /// `udpout:HOST:PORT`: send to a ground station listening there.
    UdpOut(SocketAddr),
    /// `tcpin:HOST:PORT`: accept ground stations, one at a time.
    TcpIn(SocketAddr),
    /// `tcp:HOST:PORT` (or `tcpout:`): connect to a ground station listening there.
    TcpOut(SocketAddr),
}

impl Endpoint {
    pub fn parse(address: &str) -> Result<Self, EndpointError> {
        let bad = |reason: &str| EndpointError { address: address.to_string(), reason: reason.to_string() };
        let (scheme, host_port) = address.split_once(':').ok_or_else(|| bad("no scheme"))?;
        let make: fn(SocketAddr) -> Endpoint = match scheme.to_ascii_lowercase().as_str() {
            "udpin" | "udp" => Endpoint::UdpIn,
            "udpout" => Endpoint::UdpOut,
            "tcpin" => Endpoint::TcpIn,
            "tcp" | "tcpout" => Endpoint::TcpOut,
            _ => return Err(bad(&format!("unknown scheme {scheme:?}"))),
        };
        let (host, port) = host_port
            .rsplit_once(':')
            .filter(|(host, port)| !host.is_empty() && !port.is_empty())
            .ok_or_else(|| bad("expected HOST:PORT after the scheme"))?;
        let port: u16 = port.parse().map_err(|_| bad(&format!("port {port:?} is not a number 0-65535")))?;
        let host = host.trim_start_matches('[').trim_end_matches(']');
        let addr = match host.parse::<IpAddr>() {
            Ok(ip) => SocketAddr::new(ip, port),
            // Only a name with a letter is looked up, so a mistyped IP address is an error, not a query.
            Err(_) if host.chars().any(|c| c.is_ascii_alphabetic()) => (host, port)
                .to_socket_addrs()
                .map_err(|e| bad(&format!("cannot resolve {host:?}: {e}")))?
                .next()
                .ok_or_else(|| bad(&format!("{host:?} resolves to nothing")))?,
            Err(_) => return Err(bad(&format!("{host:?} is not an IP address"))),
        };
        Ok(make(addr))
    }

    pub fn addr(&self) -> SocketAddr {
        match *self {
            Endpoint::UdpIn(a) | Endpoint::UdpOut(a) | Endpoint::TcpIn(a) | Endpoint::TcpOut(a) => a,
        }
    }

    /// The address a ground station on this machine opens to reach this end: the mirror scheme, and
    /// loopback for an unspecified (any-interface) host.
    pub fn peer_address(&self) -> String {
        let mut addr = self.addr();
        if addr.ip().is_unspecified() {
            addr.set_ip(match addr.ip() {
                IpAddr::V4(_) => IpAddr::V4(Ipv4Addr::LOCALHOST),
                IpAddr::V6(_) => IpAddr::V6(Ipv6Addr::LOCALHOST),
            });
        }
        match self {
            Endpoint::UdpIn(_) => format!("udpout:{addr}"),
            Endpoint::UdpOut(_) => format!("udpin:{addr}"),
            Endpoint::TcpIn(_) => format!("tcp:{addr}"),
            Endpoint::TcpOut(_) => format!("tcpin:{addr}"),
        }
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::UdpIn(a) => write!(f, "udpin:{a}"),
            Endpoint::UdpOut(a) => write!(f, "udpout:{a}"),
            Endpoint::TcpIn(a) => write!(f, "tcpin:{a}"),
            Endpoint::TcpOut(a) => write!(f, "tcp:{a}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn schemes_and_their_mirrors() {
        let e = Endpoint::parse("udpin:127.0.0.1:14560").unwrap();
        assert_eq!(e, Endpoint::UdpIn("127.0.0.1:14560".parse().unwrap()));
        assert_eq!(e.to_string(), "udpin:127.0.0.1:14560");
        assert_eq!(e.peer_address(), "udpout:127.0.0.1:14560");
        assert_eq!(Endpoint::parse("udp:0.0.0.0:14550").unwrap().peer_address(), "udpout:127.0.0.1:14550");
        assert_eq!(
            Endpoint::parse("UDPOUT:127.0.0.1:14550").unwrap().peer_address(),
            "udpin:127.0.0.1:14550"
        );
        assert_eq!(Endpoint::parse("tcpin:127.0.0.1:5760").unwrap().peer_address(), "tcp:127.0.0.1:5760");
        assert_eq!(
            Endpoint::parse("tcp:127.0.0.1:5760").unwrap(),
            Endpoint::parse("tcpout:127.0.0.1:5760").unwrap()
        );
        assert!(matches!(Endpoint::parse("udpin:localhost:9").unwrap(), Endpoint::UdpIn(a) if a.port() == 9));
    }

    #[test]
    fn bad_addresses_say_why() {
        for (address, reason) in [
            ("127.0.0.1", "no scheme"),
            ("serial:/dev/ttyACM0:57600", "unknown scheme"),
            ("udpin:127.0.0.1", "HOST:PORT"),
            ("udpin::14550", "HOST:PORT"),
            ("udpin:127.0.0.1:99999", "not a number"),
            ("udpin:127.0.0:14550", "not an IP address"),
        ] {
            let e = Endpoint::parse(address).unwrap_err();
            assert!(e.reason.contains(reason), "{address}: {e}");
            assert!(e.to_string().contains("expected udpin:HOST:PORT"), "{e}");
        }
    }

    proptest! {
        #[test]
        // No letters after the scheme: nothing here may query DNS.
        fn no_address_string_panics(s in "(udpin|udpout|tcp|tcpin|x)?:?[0-9.:\\[\\]]{0,24}") {
            if let Ok(e) = Endpoint::parse(&s) {
                prop_assert!(Endpoint::parse(&e.to_string()).is_ok());
            }
        }
    }
}
