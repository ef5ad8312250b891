//! The playground's router: the JSON API (`/api/health`, `/api/agents`, `/api/check`,
//! `/api/query`, `/api/view`) and the embedded page. Every error is a JSON object
//! `{"error": TEXT}` with a 4xx or 5xx status; each query runs on a blocking thread under a time
//! limit.

use std::sync::Arc;
use std::time::Duration;

use axum::Json;
use axum::Router;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{DefaultBodyLimit, State};
use axum::http::{StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;
use serde::de::DeserializeOwned;
use serde_json::{Value, json};
use spec_lang::Vocab;

use crate::Failure;
use crate::inputs::specs;
use crate::server::agents::Agents;
use crate::server::{page, view};

/// The largest request body, in bytes.
pub const MAX_BODY: usize = 16 * 1024;

/// The longest spec the server reads, in bytes: far above the shipped specs (under 200 bytes),
/// and below [`MAX_BODY`] so that a long spec gets this message, not the body's.
pub const MAX_SPEC: usize = 4096;

/// The most objectives `POST /api/check` checks a spec against (the worlds have up to six).
pub const MAX_OBJECTIVES: usize = 64;

/// The sampled episodes and their seed of a query: `query`'s defaults, so that `/api/query`
/// answers what `query --json` prints.
const EPISODES: usize = 100;
const SEED: u64 = 0;

/// What every handler shares: the agents, the time limit of one query, and the permits to
/// compute one (as many as there are cores: more queries at once than cores only share the
/// cores unevenly, while waiting for a permit is first come, first served).
struct Served {
    agents: Agents,
    limit: Duration,
    compute: tokio::sync::Semaphore,
}

type Shared = State<Arc<Served>>;

/// The router of the playground serving `agents`, each query within `limit`.
pub fn router(agents: Agents, limit: Duration) -> Router {
    let mut r = Router::new()
        .route("/api/health", get(health))
        .route("/api/agents", get(agents_listing))
        .route("/api/check", post(check))
        .route("/api/query", post(query))
        .route("/api/view", post(view_of));
    for path in page::paths() {
        r = r.route(path, get(embedded));
    }
    r.fallback(not_found)
        .layer(DefaultBodyLimit::max(MAX_BODY))
        .with_state(Arc::new(Served {
            agents,
            limit,
            compute: tokio::sync::Semaphore::new(
                std::thread::available_parallelism().map_or(1, |n| n.get()),
            ),
        }))
}

/// An error answer: its status and its message (`{"error": message}`).
#[derive(Debug)]
struct ApiError {
    status: StatusCode,
    message: String,
}

impl ApiError {
    fn new(status: StatusCode, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            message: message.into(),
        }
    }

    fn bad(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::BAD_REQUEST, message)
    }
}

/// Bad input (a spec, an objective the world lacks) is the client's, 400; anything else 500.
impl From<Failure> for ApiError {
    fn from(f: Failure) -> ApiError {
        let status = match f {
            Failure::Input(_) => StatusCode::BAD_REQUEST,
            Failure::Other(_) | Failure::Finished(_) => StatusCode::INTERNAL_SERVER_ERROR,
        };
        ApiError::new(status, f.message())
    }
}

impl From<agent::Error> for ApiError {
    fn from(e: agent::Error) -> ApiError {
        Failure::from(e).into()
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.status, Json(json!({ "error": self.message }))).into_response()
    }
}

/// The JSON request `T` of a body (over [`MAX_BODY`]: 413; not that JSON: 400 naming why).
fn request<T: DeserializeOwned>(body: Result<Bytes, BytesRejection>) -> Result<T, ApiError> {
    let bytes = body.map_err(|r| match r.status() {
        StatusCode::PAYLOAD_TOO_LARGE => ApiError::new(
            r.status(),
            format!("the request body is over the {MAX_BODY} bytes allowed"),
        ),
        s => ApiError::new(s, r.body_text()),
    })?;
    serde_json::from_slice(&bytes)
        .map_err(|e| ApiError::bad(format!("the request body is not the JSON expected: {e}")))
}

/// A spec's length against [`MAX_SPEC`].
fn check_len(spec: &str) -> Result<(), ApiError> {
    if spec.len() > MAX_SPEC {
        return Err(ApiError::bad(format!(
            "the spec is {} bytes long, more than the {MAX_SPEC} the server allows",
            spec.len()
        )));
    }
    Ok(())
}

/// `GET /api/health`.
async fn health(State(s): Shared) -> Json<Value> {
    Json(json!({ "status": "ok", "agents": s.agents.names().len() }))
}

/// `GET /api/agents`: the worlds and their agents ([`Agents::listing`]).
async fn agents_listing(State(s): Shared) -> Json<Value> {
    Json(s.agents.listing().clone())
}

/// `POST /api/check` with `{"spec": TEXT, "objectives": K}`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CheckRequest {
    spec: String,
    objectives: usize,
}

/// `POST /api/check`: the spec's canonical text, its length (characters of the canonical text,
/// the curriculum's measure) and its tokens; a bad spec is a 400 with the caret diagnostic.
async fn check(body: Result<Bytes, BytesRejection>) -> Result<Json<Value>, ApiError> {
    let req: CheckRequest = request(body)?;
    let k = req.objectives;
    if !(1..=MAX_OBJECTIVES).contains(&k) {
        return Err(ApiError::bad(format!(
            "objectives is {k}; it must be from 1 to {MAX_OBJECTIVES}"
        )));
    }
    check_len(&req.spec)?;
    let vocab = Vocab::new(k);
    let spec = specs::parse_for_vocab(&req.spec, k, &vocab)?;
    let tokens = vocab
        .encode_spec(&spec)
        .map_err(|e| ApiError::bad(e.to_string()))?;
    let canonical = spec.to_string();
    Ok(Json(json!({
        "canonical": canonical,
        "length": canonical.chars().count(),
        "tokens": tokens.len(),
    })))
}

/// `POST /api/query` and `/api/view` with `{"agent": NAME, "spec": TEXT}`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct QueryRequest {
    agent: String,
    spec: String,
}

/// The query object of `req` (what `query --json` prints), and with `map` the page's map
/// ([`view::map`]). Runs on the caller's thread: a blocking one.
fn answer(s: &Served, req: &QueryRequest, map: bool) -> Result<Value, ApiError> {
    let agent = s.agents.get(&req.agent).ok_or_else(|| {
        ApiError::new(
            StatusCode::NOT_FOUND,
            format!(
                "no agent `{}` is served (the agents: {})",
                req.agent,
                s.agents.names().join(", ")
            ),
        )
    })?;
    check_len(&req.spec)?;
    let q = &agent.query;
    let spec = specs::parse_for_agent(&req.spec, q.agent())?;
    let ans = q.answer(&spec, EPISODES, SEED)?;
    let query = q.answer_json(&spec, &ans)?;
    if !map {
        return Ok(query);
    }
    Ok(json!({ "query": query, "map": view::map(q, &spec, &ans)? }))
}

/// `work` on a blocking thread, off the async workers, once one of `compute`'s permits is free,
/// all within `limit` (over it: 503; work already started then finishes in the background, and
/// a world's exact optimum it solved stays cached).
async fn off_workers<T: Send + 'static>(
    limit: Duration,
    compute: &tokio::sync::Semaphore,
    work: impl FnOnce() -> Result<T, ApiError> + Send + 'static,
) -> Result<T, ApiError> {
    let run = async {
        let _permit = compute
            .acquire()
            .await
            .expect("the semaphore is never closed");
        tokio::task::spawn_blocking(work).await
    };
    match tokio::time::timeout(limit, run).await {
        Ok(Ok(r)) => r,
        Ok(Err(e)) => Err(ApiError::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("the query failed: {e}"),
        )),
        Err(_) => Err(ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            format!(
                "the query took longer than the {:.1} s the server allows (serve --timeout); \
                 try again: its exact optimum may be cached by then",
                limit.as_secs_f64()
            ),
        )),
    }
}

/// [`answer`] of a request body, [`off_workers`].
async fn answer_off(s: Arc<Served>, body: Result<Bytes, BytesRejection>, map: bool) -> Response {
    let result = match request::<QueryRequest>(body) {
        Ok(req) => {
            let served = s.clone();
            off_workers(s.limit, &s.compute, move || answer(&served, &req, map)).await
        }
        Err(e) => Err(e),
    };
    match result {
        Ok(v) => Json(v).into_response(),
        Err(e) => e.into_response(),
    }
}

/// `POST /api/query`: exactly the object `query --agent NAME TEXT --json` prints.
async fn query(State(s): Shared, body: Result<Bytes, BytesRejection>) -> Response {
    answer_off(s, body, false).await
}

/// `POST /api/view`: `{"query": <the query object>, "map": <what the page draws>}`.
async fn view_of(State(s): Shared, body: Result<Bytes, BytesRejection>) -> Response {
    answer_off(s, body, true).await
}

/// An embedded file of the page.
async fn embedded(uri: Uri) -> Response {
    match page::file(uri.path()) {
        Some((kind, body)) => ([(header::CONTENT_TYPE, kind)], body).into_response(),
        None => not_found(uri).await,
    }
}

/// Anything else: 404 naming the path and the endpoints.
async fn not_found(uri: Uri) -> Response {
    ApiError::new(
        StatusCode::NOT_FOUND,
        format!(
            "nothing at {}: the page is at /, the API at GET /api/health, GET /api/agents, \
             POST /api/check, POST /api/query and POST /api/view",
            uri.path()
        ),
    )
    .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::{Path, PathBuf};
    use std::sync::OnceLock;

    use agent::learn::config::TrainConfig;
    use agent::query::QueryAgent;
    use axum::body::Body;
    use axum::http::Request;
    use burn::tensor::Device;
    use http_body_util::BodyExt;
    use morl_env::{MoEnv, ObsKind, World};
    use tower::ServiceExt;

    use crate::inputs::agentfile::{self, AgentMeta, AgentModel, AnyAgent};

    /// The shipped agent the tests query.
    const NAV: &str = "5x5-o2";
    /// The untrained port agent the tests build (resource-gathering: a small exact model).
    const PORT: &str = "rg-untrained";

    fn device() -> Device {
        crate::backend::device().unwrap().0
    }

    /// An untrained small logic agent of resource-gathering (as `agent::query`'s tests build).
    fn port_agent() -> AnyAgent {
        let env = World::by_name("resource-gathering", Some(3), ObsKind::OneHot).unwrap();
        let vocab = Vocab::new(3);
        let config = TrainConfig {
            enc_hidden: 8,
            enc_layers: 1,
            q_hidden: 16,
            ..TrainConfig::default()
        };
        let model = config
            .logic_model(vocab.len(), env.obs_dim(), env.n_actions())
            .init_seeded(&device(), 5);
        AnyAgent {
            meta: AgentMeta::logic("untrained", &env, &vocab),
            config,
            env,
            model: AgentModel::Logic(model),
        }
    }

    /// A successor-feature agent in the world of [`NAV`] (no observation met: its GPI values are
    /// all 0).
    fn sf_agent() -> AnyAgent {
        let nav = agentfile::load_any(Path::new(NAV), &device()).unwrap();
        let env = nav.env;
        let policy = [spec_lang::parse("o1").unwrap()];
        let (k, a, d) = (env.n_objectives(), env.n_actions(), env.obs_dim());
        let model = agent::nets::successor::SfModel::new(k, a, d, &policy, 8).unwrap();
        AnyAgent {
            meta: AgentMeta::sf_gpi("sf-gpi", &env),
            config: nav.config,
            env,
            model: AgentModel::SfGpi(model),
        }
    }

    fn served(limit: Duration) -> Router {
        let loaded = vec![
            (
                NAV.to_string(),
                agentfile::load_any(Path::new(NAV), &device()).unwrap(),
            ),
            (PORT.to_string(), port_agent()),
        ];
        router(Agents::new(loaded, &device()).unwrap(), limit)
    }

    /// The router, built once for the tests (agents are loaded once and shared).
    fn app() -> Router {
        static APP: OnceLock<Router> = OnceLock::new();
        APP.get_or_init(|| served(Duration::from_secs(60))).clone()
    }

    /// Sends `req` to `app`; the status and the body's text.
    async fn send_text(app: Router, req: Request<Body>) -> (StatusCode, String) {
        let r = app.oneshot(req).await.unwrap();
        let status = r.status();
        let bytes = r.into_body().collect().await.unwrap().to_bytes();
        (status, String::from_utf8(bytes.to_vec()).unwrap())
    }

    /// Sends `req` to `app`; the status and the body (JSON, or a string for other bodies).
    async fn send_to(app: Router, req: Request<Body>) -> (StatusCode, Value) {
        let (status, text) = send_text(app, req).await;
        let body = serde_json::from_str(&text).unwrap_or(Value::String(text));
        (status, body)
    }

    async fn get(path: &str) -> (StatusCode, Value) {
        send_to(app(), Request::get(path).body(Body::empty()).unwrap()).await
    }

    fn post_req(path: &str, body: impl Into<Body>) -> Request<Body> {
        Request::post(path)
            .header(header::CONTENT_TYPE, "application/json")
            .body(body.into())
            .unwrap()
    }

    async fn post(path: &str, body: Value) -> (StatusCode, Value) {
        send_to(app(), post_req(path, body.to_string())).await
    }

    fn error(body: &Value) -> &str {
        body["error"].as_str().unwrap_or_else(|| panic!("{body}"))
    }

    fn runtime() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .unwrap()
    }

    #[test]
    fn health_listing_and_page() {
        runtime().block_on(async {
            let (s, v) = get("/api/health").await;
            assert_eq!(
                (s, v),
                (StatusCode::OK, json!({"status": "ok", "agents": 2}))
            );
            let (s, v) = get("/api/agents").await;
            assert_eq!(s, StatusCode::OK);
            let worlds = v["worlds"].as_array().unwrap();
            assert_eq!(worlds.len(), 2, "{v}");
            assert_eq!(worlds[0]["id"], "nav-5x5-o2");
            assert_eq!(worlds[0]["grid"], true);
            assert_eq!(worlds[0]["size"], 5);
            assert_eq!(worlds[0]["agents"][0]["name"], NAV);
            assert_eq!(worlds[0]["agents"][0]["step"], 50_000);
            let examples = worlds[0]["examples"].as_array().unwrap();
            assert!(!examples.is_empty());
            let def = specs::SpecSetDef::find(2, specs::TENTHS).unwrap();
            let file = specs::assets_dir()
                .join("specs")
                .join(def.file_name("test"));
            let test: Vec<Value> = specs::read_spec_file(&file, 2).unwrap()[..100]
                .iter()
                .map(|s| json!(s.to_string()))
                .collect();
            assert!(
                examples.iter().all(|e| test.contains(e)),
                "from the test split"
            );
            assert_eq!(worlds[1]["id"], "resource-gathering-o3");
            assert_eq!(worlds[1]["grid"], false);
            assert_eq!(worlds[1]["objective_names"].as_array().unwrap().len(), 3);
            let (s, page) = get("/").await;
            assert_eq!(s, StatusCode::OK);
            assert!(page.as_str().unwrap().contains(r#"src="/app.js""#));
            let (s, js) = get("/app.js").await;
            assert_eq!(s, StatusCode::OK);
            assert!(js.as_str().unwrap().contains("/api/view"));
            let (s, v) = get("/no-such-page").await;
            assert_eq!(s, StatusCode::NOT_FOUND);
            assert!(error(&v).contains("/no-such-page"), "{v}");
        });
    }

    #[test]
    fn check_gives_the_canonical_form_or_the_caret() {
        runtime().block_on(async {
            let (s, v) = post(
                "/api/check",
                json!({"spec": "(o2 >= 1) and o3", "objectives": 3}),
            )
            .await;
            assert_eq!(s, StatusCode::OK, "{v}");
            let canonical = spec_lang::parse("o2 >= 1 & o3").unwrap().to_string();
            assert_eq!(v["canonical"], canonical);
            assert_eq!(v["length"], canonical.chars().count());
            assert_eq!(v["tokens"], 5);
            let (s, v) = post("/api/check", json!({"spec": "o1 & & o2", "objectives": 2})).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            let Err(Failure::Input(caret)) = specs::parse_spec("o1 & & o2", Some(2)) else {
                panic!("a bad spec")
            };
            assert_eq!(error(&v), caret, "the CLI's caret diagnostic");
            assert!(error(&v).contains('^'));
            // An objective beyond the count, and a count out of range.
            let (s, v) = post("/api/check", json!({"spec": "o3", "objectives": 2})).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            assert!(error(&v).contains("o3"), "{v}");
            let (s, v) = post("/api/check", json!({"spec": "o1", "objectives": 0})).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            assert!(error(&v).contains("objectives"), "{v}");
        });
    }

    #[test]
    fn a_query_is_query_json() {
        runtime().block_on(async {
            let fresh = QueryAgent::new(
                agentfile::load_any(Path::new(NAV), &device()).unwrap(),
                device(),
            )
            .unwrap();
            for text in ["o1 & !o2", "o2 >= .5 | o1"] {
                let spec = specs::parse_for_agent(text, fresh.agent()).unwrap();
                let want = fresh
                    .answer_json(&spec, &fresh.answer(&spec, 100, 0).unwrap())
                    .unwrap();
                // The very text `query --json` prints (serde_json's float parsing is not
                // always exact to the last bit, so the texts are compared, not parsed values).
                let body = json!({"agent": NAV, "spec": text}).to_string();
                let (s, v) = send_text(app(), post_req("/api/query", body)).await;
                assert_eq!(s, StatusCode::OK, "{v}");
                assert_eq!(v, want.to_string(), "{text}");
                let want: Value = serde_json::from_str(&v).unwrap();
                // The view holds the same object, and the grid's map.
                let (s, v) = post("/api/view", json!({"agent": NAV, "spec": text})).await;
                assert_eq!(s, StatusCode::OK, "{v}");
                assert_eq!(v["query"], want);
                let m = &v["map"];
                assert_eq!(m["kind"], "grid");
                assert_eq!(m["agent"], want["policy"]);
                for key in ["rewards", "optimal"] {
                    assert_eq!(m[key].as_array().unwrap().len(), 25, "{key}");
                }
                let differ = m["differ"].as_array().unwrap();
                let (agent, optimal) = (m["agent"].as_array().unwrap(), &m["optimal"]);
                for c in 0..25 {
                    let d = differ.contains(&json!(c));
                    assert_eq!(d, agent[c] != optimal[c], "cell {c}");
                }
            }
        });
    }

    #[test]
    fn a_port_answers_with_its_path_on_its_map() {
        runtime().block_on(async {
            let (s, v) = post("/api/view", json!({"agent": PORT, "spec": "o2 & !o1"})).await;
            assert_eq!(s, StatusCode::OK, "{v}");
            let q = &v["query"];
            assert_eq!(q["env"], "resource-gathering");
            let fresh = QueryAgent::new(port_agent(), device()).unwrap();
            let spec = specs::parse_for_agent("o2 & !o1", fresh.agent()).unwrap();
            let want = fresh
                .answer_json(&spec, &fresh.answer(&spec, 100, 0).unwrap())
                .unwrap();
            // Both parsed from their texts (serde_json's float parsing is not exact to the bit).
            let want: Value = serde_json::from_str(&want.to_string()).unwrap();
            assert_eq!(q, &want);
            let m = &v["map"];
            assert_eq!(m["kind"], "port");
            assert_eq!(m["size"], 5);
            assert_eq!(m["marks"].as_array().unwrap().len(), 25);
            assert_eq!(
                m["path"].as_array().unwrap().len(),
                q["likely_path"].as_array().unwrap().len()
            );
            assert_eq!(m["objectives"][0]["cells"].as_array().unwrap().len(), 2);
            let (s, v) = post("/api/query", json!({"agent": PORT, "spec": "o2"})).await;
            assert_eq!(s, StatusCode::OK, "{v}");
            assert!(v.get("likely_path").is_some());
        });
    }

    #[test]
    fn bad_requests_are_4xx_naming_the_problem() {
        runtime().block_on(async {
            let (s, v) = post("/api/query", json!({"agent": "nobody", "spec": "o1"})).await;
            assert_eq!(s, StatusCode::NOT_FOUND);
            assert!(
                error(&v).contains("nobody") && error(&v).contains(NAV),
                "{v}"
            );
            let (s, v) = send_to(app(), post_req("/api/query", "{\"agent\": ")).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            assert!(error(&v).contains("JSON"), "{v}");
            let (s, v) = post("/api/query", json!({"agent": NAV})).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            assert!(error(&v).contains("spec"), "{v}");
            let (s, v) = post("/api/query", json!({"agent": NAV, "spec": "o1", "x": 1})).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            assert!(error(&v).contains('x'), "{v}");
            // The world has two objectives: the caret under `o3`.
            let (s, v) = post("/api/query", json!({"agent": NAV, "spec": "o1 & o3"})).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            assert!(error(&v).contains("`o3`") && error(&v).contains('^'), "{v}");
            let (s, v) = post("/api/view", json!({"agent": NAV, "spec": "o1 &"})).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            assert!(error(&v).contains("spec:1:"), "{v}");
            // A spec over the server's limit, within the body's.
            let long = vec!["o1"; MAX_SPEC / 5 + 1].join(" & ");
            assert!(long.len() > MAX_SPEC && long.len() < MAX_BODY);
            let (s, v) = post("/api/query", json!({"agent": NAV, "spec": long})).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            assert!(error(&v).contains(&MAX_SPEC.to_string()), "{v}");
            let (s, v) = post("/api/check", json!({"spec": long, "objectives": 2})).await;
            assert_eq!(s, StatusCode::BAD_REQUEST);
            assert!(error(&v).contains(&MAX_SPEC.to_string()), "{v}");
            // A body over the limit.
            let huge = json!({"agent": NAV, "spec": "o1 ".repeat(MAX_BODY)});
            let (s, v) = post("/api/query", huge).await;
            assert_eq!(s, StatusCode::PAYLOAD_TOO_LARGE);
            assert!(error(&v).contains(&MAX_BODY.to_string()), "{v}");
            // And the server goes on serving.
            let (s, _) = post("/api/query", json!({"agent": NAV, "spec": "o1"})).await;
            assert_eq!(s, StatusCode::OK);
        });
    }

    #[test]
    fn work_over_the_time_limit_is_503() {
        runtime().block_on(async {
            let slow = || {
                std::thread::sleep(Duration::from_millis(300));
                Ok(())
            };
            let one = tokio::sync::Semaphore::new(1);
            let e = off_workers(Duration::from_millis(10), &one, slow)
                .await
                .unwrap_err();
            assert_eq!(e.status, StatusCode::SERVICE_UNAVAILABLE);
            assert!(e.message.contains("longer than"), "{e:?}");
            let quick = off_workers(Duration::from_secs(5), &one, || Ok(7)).await;
            assert_eq!(quick.unwrap(), 7);
            // Waiting for a permit counts towards the limit.
            let held = one.acquire().await.unwrap();
            let e = off_workers(Duration::from_millis(10), &one, || Ok(8))
                .await
                .unwrap_err();
            assert_eq!(e.status, StatusCode::SERVICE_UNAVAILABLE);
            drop(held);
        });
    }

    #[test]
    fn agents_of_one_world_share_its_scorer_and_names_are_unique() {
        let load = |n: &str| agentfile::load_any(Path::new(n), &device()).unwrap();
        let agents = Agents::new(
            vec![
                ("a".into(), load("12x12-o3")),
                ("b".into(), load(NAV)),
                ("c".into(), load("12x12-o3-c100")),
            ],
            &device(),
        )
        .unwrap();
        let (a, b, c) = (
            agents.get("a").unwrap(),
            agents.get("b").unwrap(),
            agents.get("c").unwrap(),
        );
        assert!(Arc::ptr_eq(a.query.scorer(), c.query.scorer()));
        assert!(!Arc::ptr_eq(a.query.scorer(), b.query.scorer()));
        assert_eq!((a.world, b.world, c.world), (0, 1, 0));
        let twice = Agents::new(
            vec![("a".into(), load(NAV)), ("a".into(), load(NAV))],
            &device(),
        );
        assert!(matches!(twice, Err(Failure::Input(m)) if m.contains("`a`")));
        assert!(matches!(
            Agents::new(Vec::new(), &device()),
            Err(Failure::Input(_))
        ));
        let none = Agents::load(&[PathBuf::from("no-such-agent")], &device());
        assert!(matches!(none, Err(Failure::Input(m)) if m.contains("no-such-agent")));
    }

    #[test]
    fn an_sf_gpi_agent_is_listed_with_its_kind_and_answers() {
        let nav = agentfile::load_any(Path::new(NAV), &device()).unwrap();
        let agents = Agents::new(
            vec![(NAV.into(), nav), ("sf".into(), sf_agent())],
            &device(),
        )
        .unwrap();
        let worlds = agents.listing()["worlds"].as_array().unwrap().clone();
        assert_eq!(worlds.len(), 1, "one world, one scorer");
        let kinds: Vec<&Value> = worlds[0]["agents"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| &a["kind"])
            .collect();
        assert_eq!(kinds, [&json!("logic"), &json!("sf-gpi")]);
        let app = router(agents, Duration::from_secs(60));
        runtime().block_on(async {
            let spec = "o1 & !o2";
            let body = json!({"agent": "sf", "spec": spec}).to_string();
            let (s, text) = send_text(app.clone(), post_req("/api/query", body)).await;
            assert_eq!(s, StatusCode::OK, "{text}");
            let fresh = QueryAgent::new(sf_agent(), device()).unwrap();
            let parsed = specs::parse_for_agent(spec, fresh.agent()).unwrap();
            let want = fresh.answer_json(&parsed, &fresh.answer(&parsed, 100, 0).unwrap());
            assert_eq!(text, want.unwrap().to_string());
            let body = json!({"agent": "sf", "spec": spec}).to_string();
            let (s, v) = send_to(app, post_req("/api/view", body)).await;
            assert_eq!(s, StatusCode::OK, "{v}");
            assert_eq!(v["map"]["kind"], "grid");
            assert_eq!(v["map"]["agent"], v["query"]["policy"]);
        });
    }
}
