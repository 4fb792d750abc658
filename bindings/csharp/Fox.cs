// The Fox scenario of examples/c/fox.c through the C# binding: prints the same checksum lines.
//
//   mcs -out:fox.exe bindings/csharp/Sinew.cs bindings/csharp/Fox.cs
//   LD_LIBRARY_PATH=target/debug mono fox.exe "$SINEW_SHARED/gltf/Fox/Fox.glb"

using System;
using System.Globalization;
using Sinew;

public static class FoxProgram
{
    static void Checksum(float[] p, ref ulong h, ref double sum)
    {
        var bytes = new byte[p.Length * 4];
        Buffer.BlockCopy(p, 0, bytes, 0, bytes.Length);
        if (!BitConverter.IsLittleEndian) throw new NotSupportedException("big-endian host");
        foreach (var b in bytes)
        {
            h ^= b;
            h = unchecked(h * 0x100000001b3UL);
        }
        for (int i = 0; i + 2 < p.Length; i += 3)
            sum += (double)p[i] + 2.0 * p[i + 1] + 3.0 * p[i + 2];
    }

    static void Run(Model fox, SkinMethod method, string label)
    {
        uint walk = fox.ClipIndex("Walk"), run = fox.ClipIndex("Run");
        using (var inst = new Instance(fox, (int)walk, method))
        {
            uint events = 0;
            for (int frame = 0; frame < 90; frame++)
            {
                if (frame == 40) inst.CrossFade(run, 0.3f);
                events += inst.Advance(1.0 / 60.0).EventCount;
                inst.Evaluate();
                inst.Deform();
            }
            ulong h = 0xcbf29ce484222325UL;
            double sum = 0.0;
            uint total = 0;
            for (uint m = 0; m < fox.MeshCount; m++)
            {
                var info = fox.Mesh(m);
                var pos = new float[info.VertexCount * 3];
                var nrm = info.HasNormals != 0 ? new float[info.VertexCount * 3] : null;
                inst.ReadMesh(m, pos, nrm);
                Checksum(pos, ref h, ref sum);
                total += info.VertexCount;
            }
            Console.WriteLine(string.Format(CultureInfo.InvariantCulture,
                "fox {0}: vertices {1} events {2} fnv1a64 {3:x16} sum {4:F6}", label, total, events, h, sum));
        }
    }

    public static int Main(string[] args)
    {
        try
        {
            using (var fox = new Model(args.Length > 0 ? args[0] : "Fox.glb"))
            {
                Run(fox, SkinMethod.Dqs, "dqs");
                Run(fox, SkinMethod.Lbs, "lbs");
            }
            return 0;
        }
        catch (SinewException e)
        {
            Console.Error.WriteLine(e.Message);
            return 1;
        }
    }
}
