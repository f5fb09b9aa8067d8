// Checks the rendered Kubernetes manifests of deploy/kubernetes (the output of `kubectl kustomize`,
// on stdin) without a cluster: every object against the Kubernetes API schemas (the
// kubernetes-models package carries them), then what operators rely on: probes on the server's
// ports and paths, resources, the security context, the key Secret mounted read-only, the PDB and
// HPA selecting the Deployment's pods, and a grace period longer than the drain.
// tools/kubernetes-test.sh installs the packages and runs this, also on broken copies.
//
// Usage: node kubernetes-check.mjs --http-port 8080 --grpc-port 50051 --drain-seconds 30 <rendered.yaml
// Prints one line per check; exits 1 when any check fails.
import { parseAllDocuments } from "yaml";

const args = Object.fromEntries(
  process.argv.slice(2).reduce((pairs, arg, i, all) => (i % 2 === 0 ? [...pairs, [arg.replace(/^--/, ""), all[i + 1]]] : pairs), []));
for (const name of ["http-port", "grpc-port", "drain-seconds"]) {
  if (!(name in args)) {
    console.error(`kubernetes-check: missing --${name}`);
    process.exit(2);
  }
}
const httpPort = Number(args["http-port"]);
const grpcPort = Number(args["grpc-port"]);
const drainSeconds = Number(args["drain-seconds"]);

let failures = 0;
function check(ok, what, detail = "") {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}${!ok && detail ? `: ${detail}` : ""}`);
  if (!ok) failures++;
}

const input = await new Promise((resolve) => {
  let text = "";
  process.stdin.setEncoding("utf8");
  process.stdin.on("data", (chunk) => (text += chunk));
  process.stdin.on("end", () => resolve(text));
});
const documents = parseAllDocuments(input);
const objects = [];
for (const doc of documents) {
  if (doc.errors.length > 0) {
    check(false, "YAML parses", doc.errors.map((e) => e.message).join("; "));
    continue;
  }
  const object = doc.toJS();
  if (object) objects.push(object);
}
check(objects.length > 0, "the kustomization renders objects", "no object in the input");

// Schema validation: the model class of each apiVersion/kind validates the object against the
// API's OpenAPI schema (required fields, types, enums, formats, unknown fields).
for (const object of objects) {
  const name = `${object.kind}/${object.metadata?.name}`;
  let model;
  try {
    const module = await import(`kubernetes-models/${object.apiVersion}`);
    model = module[object.kind];
  } catch (error) {
    model = undefined;
  }
  if (!model) {
    check(false, `${name} has a known apiVersion and kind`, `no schema for ${object.apiVersion} ${object.kind}`);
    continue;
  }
  try {
    new model(object).validate();
    check(true, `${name} is valid ${object.apiVersion} ${object.kind}`);
  } catch (error) {
    const detail = (error.errors ?? [])
      .map((e) => `${e.instancePath || "/"} ${e.message}${e.params?.additionalProperty ? ` (${e.params.additionalProperty})` : ""}`)
      .join("; ") || error.message;
    check(false, `${name} is valid ${object.apiVersion} ${object.kind}`, detail);
  }
}

const byKind = (kind) => objects.filter((o) => o.kind === kind);
const deployments = byKind("Deployment");
check(deployments.length === 1, "exactly one Deployment", `found ${deployments.length}`);
if (deployments.length !== 1) {
  console.log(`kubernetes-check: ${failures} failed`);
  process.exit(1);
}
const deployment = deployments[0];
const pod = deployment.spec?.template?.spec ?? {};
const podLabels = deployment.spec?.template?.metadata?.labels ?? {};
const namespace = deployment.metadata?.namespace;

function selects(selector, labels) {
  const matchLabels = selector?.matchLabels ?? {};
  const expressions = selector?.matchExpressions ?? [];
  if (Object.keys(matchLabels).length === 0 && expressions.length === 0) return false;
  const labelsMatch = Object.entries(matchLabels).every(([k, v]) => labels[k] === v);
  const expressionsMatch = expressions.every((e) => {
    const has = Object.prototype.hasOwnProperty.call(labels, e.key);
    switch (e.operator) {
      case "In": return has && e.values.includes(labels[e.key]);
      case "NotIn": return !has || !e.values.includes(labels[e.key]);
      case "Exists": return has;
      case "DoesNotExist": return !has;
      default: return false;
    }
  });
  return labelsMatch && expressionsMatch;
}

check(selects(deployment.spec?.selector, podLabels), "the Deployment's selector selects its own pod template",
  JSON.stringify(deployment.spec?.selector));

const containers = pod.containers ?? [];
const server = containers.find((c) => (c.image ?? "").includes("fabloc")) ?? containers[0] ?? {};
const envValue = (name) => (server.env ?? []).find((e) => e.name === name)?.value;
const portNumber = (port) => {
  if (typeof port === "number") return port;
  return (server.ports ?? []).find((p) => p.name === port)?.containerPort;
};
// The server's ports: the image's defaults unless the container's env moves them.
const envPort = (name, fallback) => {
  const address = envValue(name);
  return address ? Number(address.split(":").pop()) : fallback;
};
const serverHttpPort = envPort("FABLOC_HTTP_ADDR", httpPort);
const serverGrpcPort = envPort("FABLOC_GRPC_ADDR", grpcPort);
const declaredPorts = (server.ports ?? []).map((p) => p.containerPort);
check(declaredPorts.includes(serverHttpPort) && declaredPorts.includes(serverGrpcPort),
  `the container declares the server's ports ${serverHttpPort} (HTTP) and ${serverGrpcPort} (gRPC)`,
  `declares ${JSON.stringify(declaredPorts)}`);

function checkProbe(kind, path) {
  const probe = server[kind];
  const get = probe?.httpGet;
  check(get !== undefined, `${kind} is an HTTP GET`, JSON.stringify(probe));
  if (!get) return;
  check(get.path === path, `${kind} asks ${path}`, `asks ${get.path}`);
  check(portNumber(get.port) === serverHttpPort, `${kind} is on the HTTP port ${serverHttpPort}`,
    `port ${JSON.stringify(get.port)} is ${portNumber(get.port) ?? "no declared container port"}`);
  check((get.scheme ?? "HTTP") === (envValue("FABLOC_TLS_CERT") ? "HTTPS" : "HTTP"),
    `${kind} uses the server's scheme`, `scheme ${get.scheme}`);
}
checkProbe("livenessProbe", "/healthz");
checkProbe("readinessProbe", "/readyz");

const resources = server.resources ?? {};
for (const kind of ["requests", "limits"]) {
  for (const resource of ["cpu", "memory"]) {
    check(resources[kind]?.[resource] !== undefined, `resources.${kind}.${resource} is set`);
  }
}

const podSecurity = pod.securityContext ?? {};
const security = server.securityContext ?? {};
const runAsUser = security.runAsUser ?? podSecurity.runAsUser;
check((security.runAsNonRoot ?? podSecurity.runAsNonRoot) === true, "runAsNonRoot is true");
check(runAsUser !== undefined && runAsUser !== 0, "runs as a non-zero uid", `runAsUser ${runAsUser}`);
check(security.readOnlyRootFilesystem === true, "the root file system is read-only");
check(security.allowPrivilegeEscalation === false, "privilege escalation is not allowed");
check(security.privileged !== true, "the container is not privileged");
check((security.capabilities?.drop ?? []).includes("ALL"), "all capabilities are dropped",
  `drops ${JSON.stringify(security.capabilities?.drop)}`);
// The rest of the Pod Security Standard "restricted": the runtime's seccomp profile, no added
// capability but NET_BIND_SERVICE, no host namespaces; and no API token the server never uses.
const seccomp = security.seccompProfile?.type ?? podSecurity.seccompProfile?.type;
check(seccomp === "RuntimeDefault" || seccomp === "Localhost", "a seccomp profile is set (RuntimeDefault)",
  `seccompProfile ${seccomp}`);
check((security.capabilities?.add ?? []).every((c) => c === "NET_BIND_SERVICE"), "no capability is added",
  `adds ${JSON.stringify(security.capabilities?.add)}`);
check(!pod.hostNetwork && !pod.hostPID && !pod.hostIPC, "no host network, PID or IPC namespace");
check(pod.automountServiceAccountToken === false, "no service account token is mounted");
const namespaceObject = byKind("Namespace").find((n) => n.metadata?.name === namespace);
check(namespaceObject?.metadata?.labels?.["pod-security.kubernetes.io/enforce"] === "restricted",
  `namespace ${namespace} enforces the restricted Pod Security Standard`);

// The key file: FABLOC_API_KEYS names a file inside a read-only mount of the Secret.
const keyFile = envValue("FABLOC_API_KEYS");
check(keyFile !== undefined, "FABLOC_API_KEYS names the key file");
const secretVolumes = (pod.volumes ?? []).filter((v) => v.secret);
const secretMount = (server.volumeMounts ?? []).find((m) =>
  secretVolumes.some((v) => v.name === m.name) && keyFile?.startsWith(m.mountPath.replace(/\/?$/, "/")));
check(secretMount !== undefined, `the key file ${keyFile} lies in a mounted Secret`);
if (secretMount) {
  check(secretMount.readOnly === true, "the Secret is mounted read-only");
  const volume = secretVolumes.find((v) => v.name === secretMount.name);
  const secret = byKind("Secret").find((s) => s.metadata?.name === volume.secret.secretName);
  const fileName = keyFile.slice(secretMount.mountPath.replace(/\/?$/, "/").length);
  const keys = { ...(secret?.data ?? {}), ...(secret?.stringData ?? {}) };
  check(secret !== undefined && fileName in keys, `Secret ${volume.secret.secretName} holds ${fileName}`,
    secret ? `holds ${Object.keys(keys).join(", ")}` : "no such Secret rendered");
}

// Writable places: with a read-only root, the model directory must be a volume.
const modelDir = envValue("FABLOC_MODEL_DIR") ?? "/var/lib/fabloc/models";
const modelMount = (server.volumeMounts ?? []).find((m) => m.mountPath === modelDir);
check(modelMount !== undefined && !modelMount.readOnly, `the model directory ${modelDir} is a writable volume`);
if (modelMount) {
  const volume = (pod.volumes ?? []).find((v) => v.name === modelMount.name);
  const claim = volume?.persistentVolumeClaim?.claimName;
  check(claim !== undefined && byKind("PersistentVolumeClaim").some((c) => c.metadata?.name === claim),
    `the model volume's claim ${claim} is rendered`);
}

for (const service of byKind("Service")) {
  check(selects({ matchLabels: service.spec?.selector }, podLabels), `Service/${service.metadata.name} selects the pods`);
  for (const port of service.spec?.ports ?? []) {
    const target = portNumber(port.targetPort ?? port.port);
    check(target === serverHttpPort || target === serverGrpcPort,
      `Service/${service.metadata.name} port ${port.name} reaches a server port`, `target ${JSON.stringify(port.targetPort)}`);
  }
}

const pdbs = byKind("PodDisruptionBudget");
check(pdbs.length > 0, "a PodDisruptionBudget exists");
for (const pdb of pdbs) {
  check(selects(pdb.spec?.selector, podLabels) && pdb.metadata?.namespace === namespace,
    `PodDisruptionBudget/${pdb.metadata.name} selects the Deployment's pods`, JSON.stringify(pdb.spec?.selector));
  const minAvailable = pdb.spec?.minAvailable;
  check(typeof minAvailable !== "number" || minAvailable < (deployment.spec?.replicas ?? 1),
    `PodDisruptionBudget/${pdb.metadata.name} still lets a pod be evicted`, `minAvailable ${minAvailable}`);
}

const hpas = byKind("HorizontalPodAutoscaler");
check(hpas.length > 0, "a HorizontalPodAutoscaler exists");
for (const hpa of hpas) {
  const target = hpa.spec?.scaleTargetRef ?? {};
  check(target.kind === "Deployment" && target.name === deployment.metadata.name &&
    target.apiVersion === deployment.apiVersion && hpa.metadata?.namespace === namespace,
    `HorizontalPodAutoscaler/${hpa.metadata.name} scales the Deployment`, JSON.stringify(target));
  const cpuMetric = (hpa.spec?.metrics ?? []).some((m) => m.resource?.name === "cpu");
  check(!cpuMetric || resources.requests?.cpu !== undefined, `HorizontalPodAutoscaler/${hpa.metadata.name} has a CPU request to scale against`);
}

// Shutdown: the preStop pause, then the drain (FABLOC_DRAIN_SECONDS, else the server's default),
// must both fit in the grace period, or the kubelet kills requests in flight.
const drain = Number(envValue("FABLOC_DRAIN_SECONDS") ?? drainSeconds);
const preStop = server.lifecycle?.preStop?.exec?.command ?? [];
const preStopSeconds = preStop[0] === "sleep" ? Number(preStop[1]) : 0;
const grace = pod.terminationGracePeriodSeconds ?? 30;
check(grace > preStopSeconds + drain,
  `the grace period (${grace} s) is longer than preStop (${preStopSeconds} s) plus the drain (${drain} s)`);
check(preStop.length === 0 || preStop[0] === "sleep", "preStop runs a program the image has (sleep)",
  JSON.stringify(preStop));

console.log(`kubernetes-check: ${failures === 0 ? "all checks passed" : `${failures} failed`}`);
process.exit(failures === 0 ? 0 : 1);
