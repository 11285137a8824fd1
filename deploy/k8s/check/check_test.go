// Package check decodes every manifest of deploy/k8s strictly against the
// Kubernetes API types (an unknown or misspelt field fails), as rendered by
// kustomize for each overlay, and checks them against tactool itself: the
// ports and flags against `tactool serve --help` and the image's Dockerfile,
// the probe's service name against the proto. Offline: no API server.
//
//	cd deploy/k8s/check && go test ./...   (TACTOOL_BIN: the binary, default ../../../target/release/tactool)
package check

import (
	"bytes"
	"fmt"
	"os"
	"os/exec"
	"path/filepath"
	"regexp"
	"strings"
	"testing"

	appsv1 "k8s.io/api/apps/v1"
	autoscalingv2 "k8s.io/api/autoscaling/v2"
	corev1 "k8s.io/api/core/v1"
	policyv1 "k8s.io/api/policy/v1"
	"sigs.k8s.io/kustomize/api/krusty"
	"sigs.k8s.io/kustomize/kyaml/filesys"
	"sigs.k8s.io/yaml"
)

const root = "../../.."

// render runs kustomize on an overlay and splits its output into documents.
func render(t *testing.T, overlay string) [][]byte {
	t.Helper()
	k := krusty.MakeKustomizer(krusty.MakeDefaultOptions())
	m, err := k.Run(filesys.MakeFsOnDisk(), filepath.Join("..", "overlays", overlay))
	if err != nil {
		t.Fatalf("kustomize %s: %v", overlay, err)
	}
	out, err := m.AsYaml()
	if err != nil {
		t.Fatal(err)
	}
	var docs [][]byte
	for _, d := range bytes.Split(out, []byte("\n---\n")) {
		if len(bytes.TrimSpace(d)) > 0 {
			docs = append(docs, d)
		}
	}
	return docs
}

// objects decodes each document strictly into its kind's type.
func objects(t *testing.T, overlay string) map[string]any {
	t.Helper()
	byKind := map[string]any{}
	for _, d := range render(t, overlay) {
		var meta struct{ Kind string }
		if err := yaml.Unmarshal(d, &meta); err != nil {
			t.Fatal(err)
		}
		var obj any
		switch meta.Kind {
		case "Deployment":
			obj = &appsv1.Deployment{}
		case "Service":
			obj = &corev1.Service{}
		case "HorizontalPodAutoscaler":
			obj = &autoscalingv2.HorizontalPodAutoscaler{}
		case "PodDisruptionBudget":
			obj = &policyv1.PodDisruptionBudget{}
		default:
			t.Fatalf("%s: unexpected kind %q", overlay, meta.Kind)
		}
		if err := yaml.UnmarshalStrict(d, obj); err != nil {
			t.Fatalf("%s: %s does not decode strictly: %v", overlay, meta.Kind, err)
		}
		byKind[meta.Kind] = obj
	}
	return byKind
}

func serveHelp(t *testing.T) string {
	t.Helper()
	bin := os.Getenv("TACTOOL_BIN")
	if bin == "" {
		bin = filepath.Join(root, "target/release/tactool")
	}
	out, err := exec.Command(bin, "serve", "--help").CombinedOutput()
	if err != nil {
		t.Fatalf("%s serve --help: %v (build it: cargo build --release)", bin, err)
	}
	return string(out)
}

func read(t *testing.T, path string) string {
	t.Helper()
	b, err := os.ReadFile(filepath.Join(root, path))
	if err != nil {
		t.Fatal(err)
	}
	return string(b)
}

func TestOverlaysDecodeStrictlyAndMatchTactool(t *testing.T) {
	help := serveHelp(t)
	dockerfile := read(t, "deploy/container/Dockerfile")
	proto := read(t, "proto/tactool/v1/planner.proto")
	// The image listens where the manifests say: gRPC 50051, metrics 9100.
	for _, want := range []string{`"--listen", "0.0.0.0:50051"`, `"--metrics", "0.0.0.0:9100"`} {
		if !strings.Contains(dockerfile, want) {
			t.Fatalf("the Dockerfile's ENTRYPOINT lacks %s", want)
		}
	}
	pkg := regexp.MustCompile(`(?m)^package ([\w.]+);`).FindStringSubmatch(proto)
	svc := regexp.MustCompile(`(?m)^service (\w+) `).FindStringSubmatch(proto)
	if pkg == nil || svc == nil {
		t.Fatal("planner.proto: no package or service")
	}
	service := pkg[1] + "." + svc[1]

	for _, overlay := range []string{"dev", "prod"} {
		objs := objects(t, overlay)
		d, ok := objs["Deployment"].(*appsv1.Deployment)
		if !ok {
			t.Fatalf("%s: no Deployment", overlay)
		}
		pod := d.Spec.Template.Spec
		if len(pod.Containers) != 1 {
			t.Fatalf("%s: %d containers", overlay, len(pod.Containers))
		}
		c := pod.Containers[0]
		// Every flag the manifest passes is one `tactool serve` has.
		for _, a := range c.Args {
			if strings.HasPrefix(a, "--") && !strings.Contains(help, a+" ") {
				t.Errorf("%s: %s is not a flag of `tactool serve`", overlay, a)
			}
		}
		ports := map[string]int32{}
		for _, p := range c.Ports {
			ports[p.Name] = p.ContainerPort
		}
		if ports["grpc"] != 50051 || ports["metrics"] != 9100 {
			t.Errorf("%s: ports %v", overlay, ports)
		}
		if g := c.ReadinessProbe.GRPC; g == nil || g.Port != 50051 || g.Service == nil || *g.Service != service {
			t.Errorf("%s: readiness probe %+v, want gRPC on 50051 for %s", overlay, c.ReadinessProbe, service)
		}
		if c.ImagePullPolicy != corev1.PullNever {
			t.Errorf("%s: imagePullPolicy %q: a local image must not be pulled", overlay, c.ImagePullPolicy)
		}
		sc := c.SecurityContext
		if sc == nil || sc.ReadOnlyRootFilesystem == nil || !*sc.ReadOnlyRootFilesystem {
			t.Errorf("%s: root filesystem not read-only", overlay)
		}
		if p := pod.SecurityContext; p == nil || p.RunAsNonRoot == nil || !*p.RunAsNonRoot {
			t.Errorf("%s: not runAsNonRoot", overlay)
		}
		tmp := false
		for _, m := range c.VolumeMounts {
			tmp = tmp || m.MountPath == "/tmp"
		}
		if !tmp {
			t.Errorf("%s: /tmp (the workers' socket) is not a volume", overlay)
		}
		if c.Lifecycle == nil || c.Lifecycle.PreStop == nil {
			t.Errorf("%s: no preStop", overlay)
		}
		grace := int64(0)
		for i, a := range c.Args {
			if a == "--grace-secs" && i+1 < len(c.Args) {
				fmt.Sscan(c.Args[i+1], &grace)
			}
		}
		if pod.TerminationGracePeriodSeconds == nil || *pod.TerminationGracePeriodSeconds <= grace+5 {
			t.Errorf("%s: terminationGracePeriodSeconds must exceed preStop + --grace-secs %d", overlay, grace)
		}
		if a := d.Spec.Template.Annotations; a["prometheus.io/scrape"] != "true" || a["prometheus.io/port"] != "9100" {
			t.Errorf("%s: Prometheus annotations %v", overlay, a)
		}
		s, ok := objs["Service"].(*corev1.Service)
		if !ok || s.Spec.ClusterIP != "None" {
			t.Errorf("%s: the Service must be headless (client-side balancing)", overlay)
		}
		_, hasHPA := objs["HorizontalPodAutoscaler"]
		switch overlay {
		case "dev":
			if d.Spec.Replicas == nil || *d.Spec.Replicas != 1 || hasHPA {
				t.Errorf("dev: want 1 replica and no HPA")
			}
		case "prod":
			if d.Spec.Replicas != nil {
				t.Errorf("prod: replicas beside the HPA would reset its count on every apply")
			}
			if !hasHPA || objs["PodDisruptionBudget"] == nil {
				t.Errorf("prod: want an HPA and a PDB")
			}
		}
	}
}
