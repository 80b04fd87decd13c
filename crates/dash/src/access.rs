//! Who may see the map: the bind policy (loopback, or beyond it only with a token) and the token
//! check on every request, the WebSocket upgrade included.

use std::net::{SocketAddr, TcpListener, ToSocketAddrs};
use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use subtle::ConstantTimeEq;

use crate::server::{DashConfig, DashError};

impl DashConfig {
    /// Checks the address and the token as `Dashboard::start` will, without binding: the address
    /// parses, a token is sound, and an address beyond loopback has one. The first address it names.
    pub fn check(&self) -> Result<SocketAddr, DashError> {
        let bind = &self.bind;
        let address_error = |why: String| DashError::Address { bind: bind.clone(), why };
        let addrs: Vec<SocketAddr> =
            bind.to_socket_addrs().map_err(|e| address_error(e.to_string()))?.collect();
        let addr = *addrs.first().ok_or_else(|| address_error("it names no address".into()))?;
        if let Some(token) = &self.token
            && !valid_token(token)
        {
            return Err(DashError::BadToken);
        }
        if self.token.is_none() && addrs.iter().any(|a| !a.ip().is_loopback()) {
            return Err(DashError::NeedsToken { bind: bind.clone() });
        }
        Ok(addr)
    }
}

/// Binds `config.bind`, refusing an address beyond loopback without a token.
pub(crate) fn bind(config: &DashConfig) -> Result<TcpListener, DashError> {
    let addr = config.check()?;
    let listener = TcpListener::bind(addr).map_err(|source| DashError::Bind { addr, source })?;
    listener.set_nonblocking(true).map_err(|source| DashError::Bind { addr, source })?;
    Ok(listener)
}

fn valid_token(token: &str) -> bool {
    token.len() >= 8 && token.bytes().all(|b| b.is_ascii_alphanumeric() || b"._~-".contains(&b))
}

#[derive(Deserialize)]
struct TokenQuery {
    token: Option<String>,
}

/// Every request carries the token, when there is one: `?token=T` (the page's way) or
/// `Authorization: Bearer T`. Compared in constant time.
pub(crate) async fn check_token(
    State(token): State<Option<Arc<str>>>,
    request: Request,
    next: Next,
) -> Response {
    let Some(expected) = token else { return next.run(request).await };
    let from_query =
        axum::extract::Query::<TokenQuery>::try_from_uri(request.uri()).ok().and_then(|q| q.0.token);
    let from_header = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::to_string);
    let matches = |given: &Option<String>| {
        given.as_deref().is_some_and(|g| bool::from(g.as_bytes().ct_eq(expected.as_bytes())))
    };
    if matches(&from_query) || matches(&from_header) {
        next.run(request).await
    } else {
        (
            StatusCode::UNAUTHORIZED,
            [(header::WWW_AUTHENTICATE, "Bearer")],
            "foxhunt live map: this address needs its token; open it as http://HOST:PORT/?token=YOUR_TOKEN (the --dash-token given to foxhunt)\n",
        )
            .into_response()
    }
}
