//! The Kubernetes manifests under deploy/ carry what the service needs: probes on the health
//! endpoints, resource requests and limits, a Service and a CPU autoscaler.
fn read(name: &str) -> String {
    std::fs::read_to_string(format!("{}/deploy/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

#[test]
fn manifests_probe_health_limit_resources_and_autoscale() {
    let d = read("deployment.yaml");
    for needle in [
        "kind: Deployment",
        "livenessProbe:",
        "path: /healthz",
        "readinessProbe:",
        "path: /readyz",
        "requests:",
        "limits:",
        "cpu: \"2\"",
        "containerPort: 8080",
        "WHEELOPT_ADDR",
        "0.0.0.0:8080",
        "runAsNonRoot: true",
    ] {
        assert!(d.contains(needle), "deployment.yaml lacks {needle:?}");
    }
    let s = read("service.yaml");
    assert!(s.contains("kind: Service") && s.contains("targetPort: http"));
    let h = read("hpa.yaml");
    for needle in [
        "kind: HorizontalPodAutoscaler",
        "name: wheelopt",
        "name: cpu",
        "averageUtilization",
    ] {
        assert!(h.contains(needle), "hpa.yaml lacks {needle:?}");
    }
    let k = read("kustomization.yaml");
    for f in ["deployment.yaml", "service.yaml", "hpa.yaml"] {
        assert!(k.contains(f));
    }
    // The Deployment's user is the image's.
    let docker =
        std::fs::read_to_string(format!("{}/Dockerfile", env!("CARGO_MANIFEST_DIR"))).unwrap();
    assert!(docker.contains("10001") && d.contains("runAsUser: 10001"));
}
