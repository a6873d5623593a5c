<scene version="3.0.0">
  <shape type="sphere">
     <bsdf type="phong"><float name="exponent" value="-3"/></bsdf>
  </shape>
</scene>
